"""One batch job, where a worker runs it: the part sliced as ``nozzlepath slice`` does, the outputs sent back as bytes.

A job gets its input files as bytes (read once by the driver), so a worker on another machine needs no shared
folder; it writes them to a temporary folder under their own names, runs ``slice``'s own code on them and sends back
the G-code, the JSON report and the table's headline numbers. The driver writes the files.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import time
from dataclasses import dataclass

from ..cli import slice as slice_cli
from ..errors import CollisionError, NozzlePathError, UnprintableError
from ..fileio import json_bytes
from .spec import Job, slice_parser

#: A job's outcome: sliced, refused because the nozzle cannot reach the top, or failed with an error.
STATUSES = ("ok", "unprintable", "collision", "error")


@dataclass(frozen=True)
class JobResult:
    """What a job sends back. ``status`` one of :data:`STATUSES`; ``error`` its message ("" when ok); ``gcode`` and
    ``report`` the files' bytes (None unless ok); ``headline`` the report's numbers for the table; ``warnings`` what
    the slice printed to stderr; ``wall_s`` the job's wall time in the worker, s."""

    index: int
    status: str
    error: str
    gcode: bytes | None
    report: bytes | None
    headline: dict
    warnings: str
    wall_s: float


def failed(job: Job, message: str, *, status: str = "error", warnings: str = "", wall_s: float = 0.0) -> JobResult:
    """The result of a job that made no files."""
    return JobResult(index=job.index, status=status, error=message, gcode=None, report=None, headline={},
                     warnings=warnings, wall_s=wall_s)


def headline(report: dict) -> dict:
    """The table's numbers from a slice report: print time (s), filament (mm), the self-check's top-surface interior
    RMS (mm) and collisions, and the conformal share (the shells' part of the filament, 0 .. 1)."""
    from ..paths.part.runs import SHELL_FEATURES

    features = report["features"]
    total = sum(f["filament_mm"] for f in features.values())
    shells = sum(f["filament_mm"] for k, f in features.items() if k in SHELL_FEATURES)
    check = report["self_check"]
    return {"print_time_s": report["est_print_time_s"], "filament_mm": report["filament_mm"],
            "top_rms_mm": check["top_interior"]["rms_mm"], "collisions": check["collisions"],
            "conformal_share": shells / total if total > 0 else 0.0}


def run_job(job: Job, *data: bytes) -> JobResult:
    """Slice ``job`` with ``data``, the bytes of ``job.inputs`` in order; every refusal or failure is a result, never
    an exception (a KeyboardInterrupt still stops it)."""
    t0 = time.perf_counter()
    err = io.StringIO()
    with tempfile.TemporaryDirectory(prefix="nozzlepath-batch-") as tmp:
        paths, labels = {}, {}
        for k, (path, blob) in enumerate(zip(job.inputs, data, strict=True)):
            os.mkdir(os.path.join(tmp, str(k)))
            paths[path] = os.path.join(tmp, str(k), os.path.basename(path))
            labels[paths[path]] = dict(job.labels).get(path, path)
            with open(paths[path], "wb") as fh:
                fh.write(blob)

        def named(text: str) -> str:  # the spec's names for the temporary files
            for new, label in labels.items():
                text = text.replace(new, label)
            return text

        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                args = slice_parser().parse_args(job.argv(paths) + ["--quiet"])
                printer = slice_cli.printer_from_args(args)
                params, machine = slice_cli.params_from_args(args, printer)
                sliced = slice_cli.slice_from_args(args, printer, params, machine)
        except UnprintableError as exc:
            return failed(job, named(str(exc)), status="unprintable", warnings=named(_lines(err)),
                          wall_s=time.perf_counter() - t0)
        except CollisionError as exc:
            return failed(job, named(str(exc)), status="collision", warnings=named(_lines(err)),
                          wall_s=time.perf_counter() - t0)
        except NozzlePathError as exc:
            return failed(job, named(str(exc)), warnings=named(_lines(err)), wall_s=time.perf_counter() - t0)
        except Exception as exc:  # a bug in one job is that job's row, not the end of the batch
            return failed(job, named(f"{type(exc).__name__}: {exc}"), warnings=named(_lines(err)),
                          wall_s=time.perf_counter() - t0)
        return JobResult(index=job.index, status="ok", error="", gcode=sliced.text.encode("utf-8"),
                         report=json_bytes(sliced.report), headline=headline(sliced.report),
                         warnings=named(_lines(err)), wall_s=time.perf_counter() - t0)


def _lines(buffer: io.StringIO) -> str:
    """What a job printed, one line (lines joined by " | ")."""
    return " | ".join(line.strip() for line in buffer.getvalue().splitlines() if line.strip())
