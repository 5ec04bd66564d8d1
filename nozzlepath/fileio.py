"""File I/O: inputs read with a size bound and one error message; outputs checked against the inputs and
written whole, as a set, or not at all.

Output safety (every CLI call goes through :func:`check_outputs` before its work and :func:`write_outputs`
after it)::

    inputs = {"SURFACE": args.surface, "--nozzle": args.nozzle}          # None entries are skipped
    outputs = {"-o/--output": args.output, "--json": args.json}
    check_outputs(inputs, outputs)                    # before any work: exit 2 if an output is an input
    ...                                               # the work; build every output's bytes in memory
    write_outputs(inputs, {"-o/--output": (args.output, gcode_bytes), "--json": (args.json, json_bytes(report))})

:func:`write_outputs` checks again, writes every file to a temporary beside its target, and renames them
onto their targets only once all of them are complete; any ``OSError`` (a read-only folder, a full disk)
removes every temporary and becomes an :class:`~nozzlepath.errors.OutputError` naming the flag and file
(CLI exit 2), so a failed call leaves no output behind and no target is partial. Temporaries are named
``.<target name>.nozzlepath-tmp-<random>`` and each is held under an exclusive ``flock`` while it exists;
a later call writing into the same folder removes the ones whose lock is free (their writer died, e.g.
by SIGKILL) and that are older than :data:`STALE_TMP_S`.

Whole sets. The first output handed to :func:`write_outputs` is the call's *primary* (``-o/--output``
where the verb has one; else ``--json``). Every temporary is written and ``fsync``-ed first; then, where
the call writes more than one file, an old file at the primary's path is removed, the other outputs are
renamed onto their targets, and the primary is renamed **last** (each step made durable with an ``fsync``
of its folder before the next). What holds, whatever stops the call (a SIGKILL between two renames, a
power loss):

1. every file on disk is whole: its old contents or the new ones, never a part;
2. **a primary on disk means a whole set**: every other output that call was asked for lies beside it,
   written by the same call. A primary that is missing means the set is not whole (the other files may
   be new or old): a reader checks for the primary, nothing else.

A failed rename or a Ctrl-C during the renames (SIGINT is held back while they run) removes the targets
renamed so far, so a call that fails or is interrupted leaves none of its outputs (old ones included:
they were replaced).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import io
import json
import os
import signal
import stat
import tempfile
import threading
import time
import zipfile

import numpy as np

from .errors import InputError, OutputError

#: Default bound (MiB) on a large input (a surface array, a G-code file); the environment variable
#: ``NOZZLEPATH_MAX_INPUT_MB`` raises or lowers it.
DEFAULT_MAX_INPUT_MB = 512
MAX_INPUT_ENV = "NOZZLEPATH_MAX_INPUT_MB"
#: Marks a temporary output file of nozzlepath: ``.<target name>`` + this + a random suffix.
TMP_MARK = ".nozzlepath-tmp-"
#: A temporary whose lock is free is removed by a later call once it is this old (seconds): a writer
#: that has created its temporary but not yet locked it is never mistaken for a dead one.
STALE_TMP_S = 2.0
#: Set by a Ctrl-C handler (the CLI's, :func:`nozzlepath.cli.common.run_guarded`): :func:`write_outputs` then
#: writes nothing, even where the ``KeyboardInterrupt`` itself was swallowed on its way up (numba's compiler calls
#: back into Python through ctypes, which prints an exception raised there and goes on).
INTERRUPTED = threading.Event()
# Target names are kept to this many characters inside a temporary's name (the folder's name limit).
_TMP_NAME_CHARS = 160


def max_input_bytes() -> int:
    """The bound on a large input in bytes: ``NOZZLEPATH_MAX_INPUT_MB`` (MiB, > 0) or :data:`DEFAULT_MAX_INPUT_MB`."""
    text = os.environ.get(MAX_INPUT_ENV)
    if text is None or not text.strip():
        return DEFAULT_MAX_INPUT_MB << 20
    try:
        mb = float(text)
    except ValueError:
        mb = float("nan")
    if not (0 < mb < 2**43):
        raise InputError(f"{MAX_INPUT_ENV} must be a size in MiB, > 0, got {text[:40]!r}")
    return int(round(mb * (1 << 20)))


def too_large(what: str, path, size: int, limit: int) -> str:
    """The message refusing an input over ``limit`` bytes, saying how to raise the bound."""
    return (f"{what} {path} is too large ({_mib(size)} MiB, more than the limit of {_mib(limit)} MiB); "
            f"set {MAX_INPUT_ENV} to a larger size in MiB to read it")


def _mib(n: int) -> str:
    return f"{n / (1 << 20):.4g}"


def open_input(path, what: str, error):
    """An open binary file for the input ``path``, or ``error`` saying which ``what`` cannot be read.

    Devices (``/dev/zero``, ``/dev/urandom``) and folders are refused; pipes are accepted.
    """
    path = os.fspath(path)
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    mode = os.fstat(fh.fileno()).st_mode
    if not (stat.S_ISREG(mode) or stat.S_ISFIFO(mode)):
        fh.close()
        kind = "a folder" if stat.S_ISDIR(mode) else "a device or special file"
        raise error(f"cannot read {what} {path}: it is {kind}, not a regular file")
    return fh


def read_input(path, what: str, error, *, max_bytes: int | None = None) -> bytes:
    """The bytes of an input file, or ``error`` saying which ``what`` (e.g. "G-code file") could not be read.

    At most ``max_bytes`` bytes (default :func:`max_input_bytes`) are read; a longer file is refused without
    reading the rest.
    """
    limit = max_input_bytes() if max_bytes is None else int(max_bytes)
    with open_input(path, what, error) as fh:
        try:
            size = os.fstat(fh.fileno()).st_size
            if size > limit:
                raise error(too_large(what, os.fspath(path), size, limit))
            data = _read_at_most(fh, limit + 1, size)
        except OSError as exc:
            raise error(f"cannot read {what} {os.fspath(path)}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(too_large(what, os.fspath(path), len(data), limit))
    return data


def _read_at_most(fh, most: int, size: int) -> bytes:
    """Up to ``most`` bytes of ``fh``, in reads of the file's ``size`` (+ 1, to see it end) or 1 MiB (a pipe): no
    buffer of ``most`` bytes is asked for up front (under an address-space limit that alone fails)."""
    parts, total = [], 0
    while total < most:
        part = fh.read(min(max(size + 1 - total, 1 << 20), most - total))
        if not part:
            break
        parts.append(part)
        total += len(part)
    return parts[0] if len(parts) == 1 else b"".join(parts)


def _identity(path):
    """(resolved path, (st_dev, st_ino) or None) of ``path``; symbolic links followed."""
    real = os.path.realpath(os.fspath(path))
    try:
        st = os.stat(real)
    except OSError:
        return real, None
    return real, (st.st_dev, st.st_ino)


def check_outputs(inputs: dict, outputs: dict) -> None:
    """Refuse (:class:`OutputError`, CLI exit 2) an output that is one of the inputs or another output.

    Parameters
    ----------
    inputs : dict
        flag (as the user typed it, e.g. ``"--nozzle"``, ``"SURFACE"``) -> path or None.
    outputs : dict
        flag -> path, or (path, bytes) as for :func:`write_outputs`, or None.

    Paths are compared resolved (``./a.npy``, ``/abs/a.npy`` and a symbolic link to it are one file) and,
    where the file exists, by device and inode (hard links).
    """
    seen = []
    for flag, path in inputs.items():
        if path is not None:
            seen.append(("input", flag, path, *_identity(path)))
    for flag, value in outputs.items():
        path = value[0] if isinstance(value, tuple) else value
        if path is None:
            continue
        real, ident = _identity(path)
        for kind, other_flag, other_path, other_real, other_ident in seen:
            if real == other_real or (ident is not None and ident == other_ident):
                what = "an input" if kind == "input" else "another output"
                raise OutputError(f"{flag} {os.fspath(path)} is {what} of this call ({other_flag} "
                                  f"{os.fspath(other_path)}); refusing to overwrite it: name another file")
        seen.append(("output", flag, path, real, ident))


def _tmp_prefix(target: str) -> str:
    return "." + os.path.basename(target)[:_TMP_NAME_CHARS] + TMP_MARK


def clean_stale_temporaries(folder: str, prefix: str = ".") -> int:
    """Remove nozzlepath's leftover temporaries in ``folder`` (whose names start with ``prefix``): those
    no process holds locked and older than :data:`STALE_TMP_S`. Returns how many were removed."""
    removed = 0
    try:
        names = [n for n in os.listdir(folder) if n.startswith(prefix) and TMP_MARK in n]
    except OSError:
        return 0
    now = time.time()
    for name in names:
        tmp = os.path.join(folder, name)
        try:
            fd = os.open(tmp, os.O_RDONLY | os.O_NOFOLLOW)
        except OSError:
            continue
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode) or now - st.st_mtime < STALE_TMP_S:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # its writer is alive
            os.unlink(tmp)
            removed += 1
        except OSError:
            pass
        finally:
            os.close(fd)
    return removed


def write_outputs(inputs: dict, outputs: dict) -> None:
    """Write every output of one call, or none: refuse collisions, write temporaries, then rename them all.

    Parameters
    ----------
    inputs : dict
        flag -> input path or None (as for :func:`check_outputs`).
    outputs : dict
        flag -> (path, bytes), or None for an output not asked for. Build the bytes with
        :func:`json_bytes`, :func:`npy_bytes`, :func:`png_bytes` or ``text.encode()``.

    Raises
    ------
    OutputError
        An output is an input or another output, or writing failed (the message names the flag, the file
        and the system's reason); nothing is left behind then.
    """
    outputs = {k: v for k, v in outputs.items() if v is not None and v[0] is not None}
    check_outputs(inputs, outputs)
    staged = []  # (flag, target, tmp, fd)
    try:
        for flag, (path, data) in outputs.items():
            target = os.fspath(path)
            folder = os.path.dirname(os.path.abspath(target))
            if os.path.isdir(target):
                raise OutputError(f"cannot write {flag} {target}: it is a folder; no output was written")
            clean_stale_temporaries(folder, _tmp_prefix(target))
            try:
                fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(target), dir=folder)
            except OSError as exc:
                raise _failed(flag, target, exc) from None
            staged.append((flag, target, tmp, fd))
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view):]
                os.fchmod(fd, 0o644)
                os.fsync(fd)
            except OSError as exc:
                raise _failed(flag, target, exc) from None
        with _sigint_deferred() as interrupted:
            _commit(staged, interrupted)
        staged_done, staged = staged, []
        for _, _, _, fd in staged_done:
            os.close(fd)
    finally:
        for _, _, tmp, fd in staged:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            try:
                os.close(fd)
            except OSError:
                pass


@contextlib.contextmanager
def _sigint_deferred():
    """SIGINT held back (in the main thread) while the body runs; yields ``taken()``: whether one came (it is
    then consumed, for the body to raise ``KeyboardInterrupt`` itself)."""
    can_block = threading.current_thread() is threading.main_thread()

    def taken() -> bool:
        if not (can_block and signal.SIGINT in signal.sigpending()):
            return False
        signal.sigwait({signal.SIGINT})
        return True

    try:  # blocked inside the try: a Ctrl-C raised right after the block still unblocks it (else every child
        if can_block:  # process, which inherits the mask, would ignore Ctrl-C)
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        yield taken
    finally:
        if can_block:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _fsync_folder(path: str) -> None:
    """Make the renames and removals in ``path``'s folder durable (where the file system allows it)."""
    try:
        fd = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _commit(staged, interrupted) -> None:
    """Rename the staged temporaries onto their targets, the primary (the first) last; see the module docstring.

    A failed rename or a Ctrl-C during the renames (``interrupted()`` true once they are done) removes every
    target renamed so far, so the call leaves none of its outputs.
    """
    if INTERRUPTED.is_set():
        raise KeyboardInterrupt
    if not staged:
        return
    primary, others = staged[0], staged[1:]
    if others:  # a primary on disk is never one call older than the files beside it
        try:
            os.unlink(primary[1])
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise _failed(primary[0], primary[1], exc) from None
        _fsync_folder(primary[1])
    done = []
    try:
        for flag, target, tmp, _ in [*others, primary]:
            try:
                os.replace(tmp, target)
            except OSError as exc:
                raise _failed(flag, target, exc) from None
            done.append(target)
            if target is not primary[1]:
                _fsync_folder(target)
        _fsync_folder(primary[1])
        if interrupted() or INTERRUPTED.is_set():
            raise KeyboardInterrupt  # the Ctrl-C held back during the renames
    except BaseException:
        for target in reversed(done):
            try:
                os.unlink(target)
            except OSError:
                pass
        raise


def _failed(flag, target, exc: OSError) -> OutputError:
    reason = exc.strerror or errno.errorcode.get(exc.errno, str(exc))
    return OutputError(f"cannot write {flag} {target}: {reason}; no output was written")


def json_bytes(obj) -> bytes:
    """JSON with sorted keys and a trailing newline, so equal reports give equal bytes."""
    return (json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n").encode("utf-8")


def npy_bytes(array) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    return buf.getvalue()


def npz_bytes(**arrays) -> bytes:
    """An uncompressed ``.npz`` (as ``np.savez``) with fixed member dates, so equal arrays give equal bytes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            zf.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)), npy_bytes(arrays[name]))
    return buf.getvalue()


def png_bytes(fig) -> bytes:
    """A matplotlib figure as PNG with fixed metadata (no timestamps)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    return buf.getvalue()


def write_bytes_atomic(path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and an atomic rename."""
    write_outputs({}, {"output": (path, data)})


def write_text_atomic(path, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path, obj) -> None:
    """JSON with sorted keys and a trailing newline, so equal reports give equal bytes."""
    write_bytes_atomic(path, json_bytes(obj))


def write_npy_atomic(path, array) -> None:
    write_bytes_atomic(path, npy_bytes(array))


def save_figure_atomic(fig, path) -> None:
    """Save a matplotlib figure as PNG with fixed metadata (no timestamps), atomically."""
    write_bytes_atomic(path, png_bytes(fig))
