"""Whole output sets (``nozzlepath.fileio``, "Whole sets"): a writer killed (SIGKILL) between any two of its
renames leaves every file whole and, where the primary is on disk, the whole set of that call beside it; a
failed rename or a Ctrl-C during the renames leaves none of the call's outputs."""

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from nozzlepath import fileio
from nozzlepath.cli import main
from nozzlepath.errors import OutputError

# Writes the set of ``sys.argv[1]`` (JSON: [[flag, path, text], ...], the primary first) and kills itself with
# SIGKILL just before rename number ``sys.argv[2]`` (0 = the first); -1 lets it finish.
KILLED_WRITER = textwrap.dedent("""
    import json, os, signal, sys
    from nozzlepath import fileio
    outputs, kill_at = json.loads(sys.argv[1]), int(sys.argv[2])
    real, count = os.replace, [0]
    def replace(src, dst):
        if count[0] == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        count[0] += 1
        real(src, dst)
    fileio.os.replace = replace
    fileio.write_outputs({}, {flag: (path, text.encode()) for flag, path, text in outputs})
""")


def _state(paths):
    return {p: (Path(p).read_text() if os.path.exists(p) else None) for p in paths}


@pytest.mark.parametrize("n_outputs, kill_at", [(2, 0), (2, 1), (2, -1), (3, 0), (3, 1), (3, 2), (3, -1)])
def test_a_writer_killed_between_renames_leaves_whole_files_and_a_primary_only_with_its_set(
        tmp_path, n_outputs, kill_at):
    paths = [str(tmp_path / f"out{k}.txt") for k in range(n_outputs)]
    for p in paths:  # the set an earlier call left
        Path(p).write_text(f"old {p}")
    outputs = [[f"--flag{k}", p, f"new {p} " + "x" * 10000] for k, p in enumerate(paths)]
    r = subprocess.run([sys.executable, "-c", KILLED_WRITER, json.dumps(outputs), str(kill_at)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == (0 if kill_at < 0 else -signal.SIGKILL), r.stderr
    state = _state(paths)
    new = {p: text for _, p, text in outputs}
    for p, text in state.items():  # 1. every file whole: old or new, never a part
        assert text in (None, f"old {p}", new[p])
    primary = paths[0]
    if kill_at < 0:
        assert state == new
    else:
        assert state[primary] is None  # the primary is renamed last, and an old one removed first
    if state[primary] is not None:  # 2. a primary on disk: the whole set of its call beside it
        assert state == new
    leftovers = [n for n in os.listdir(tmp_path) if fileio.TMP_MARK in n]
    assert (leftovers == []) == (kill_at < 0)  # a killed writer's temporaries stay (cleaned by a later call)


def test_one_output_replaces_its_old_file_without_removing_it_first(tmp_path, monkeypatch):
    target = tmp_path / "o.gcode"
    target.write_text("old")
    seen = []
    real = os.replace
    monkeypatch.setattr(fileio.os, "replace", lambda s, d: (seen.append(os.path.exists(d)), real(s, d)))
    fileio.write_outputs({}, {"-o": (str(target), b"new")})
    assert seen == [True] and target.read_text() == "new"


def test_a_failed_rename_removes_what_was_renamed(tmp_path, monkeypatch):
    paths = [tmp_path / "a.gcode", tmp_path / "a.json", tmp_path / "a.png"]
    for p in paths:
        p.write_text("old")
    real, calls = os.replace, []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        real(src, dst)

    monkeypatch.setattr(fileio.os, "replace", replace)
    with pytest.raises(OutputError, match="--plot .*a.png: Input/output error; no output was written"):
        fileio.write_outputs({}, {"-o": (str(paths[0]), b"g"), "--json": (str(paths[1]), b"j"),
                                  "--plot": (str(paths[2]), b"p")})
    assert calls == [str(paths[1]), str(paths[2])]  # the others first, the primary last
    assert os.listdir(tmp_path) == ["a.png"] and paths[2].read_text() == "old"  # the one whose rename failed


def test_ctrl_c_during_the_renames_is_held_back_then_leaves_no_output(tmp_path, monkeypatch):
    paths = [tmp_path / "a.gcode", tmp_path / "a.json"]
    real = os.replace

    def replace(src, dst):  # Ctrl-C arrives between the two renames
        os.kill(os.getpid(), signal.SIGINT)
        real(src, dst)

    monkeypatch.setattr(fileio.os, "replace", replace)
    with pytest.raises(KeyboardInterrupt):
        fileio.write_outputs({}, {"-o": (str(paths[0]), b"g"), "--json": (str(paths[1]), b"j")})
    assert os.listdir(tmp_path) == []
    assert signal.SIGINT not in signal.sigpending()  # taken once, not delivered a second time


def test_slice_killed_between_its_renames_leaves_no_gcode(tmp_path, monkeypatch):
    """The issue's case: ``slice -o o.gcode --json r.json`` killed between the two renames."""
    y, x = np.mgrid[0:21, 0:21] * 0.4
    np.save(tmp_path / "s.npy", 1.0 + 0.5 * np.exp(-((x - 4) ** 2 + (y - 4) ** 2) / 8))
    script = textwrap.dedent("""
        import os, signal, sys
        from nozzlepath import fileio
        from nozzlepath.cli import main
        real = os.replace
        def replace(src, dst):
            if dst.endswith(".gcode"):
                os.kill(os.getpid(), signal.SIGKILL)
            real(src, dst)
        fileio.os.replace = replace
        sys.exit(main(sys.argv[1:]))
    """)
    (tmp_path / "o.gcode").write_text("an older slice")
    argv = ["slice", "s.npy", "--spacing", "0.4", "-o", "o.gcode", "--json", "r.json", "--quiet"]
    r = subprocess.run([sys.executable, "-c", script, *argv], cwd=tmp_path, capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)), timeout=300)  # this checkout
    assert r.returncode == -signal.SIGKILL, r.stderr
    assert not (tmp_path / "o.gcode").exists()  # no primary: the reader knows the set is not whole
    assert json.loads((tmp_path / "r.json").read_text())["layers"] > 0  # whole, though without its G-code
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 0 and (tmp_path / "o.gcode").read_text().startswith(";")  # a later call: the whole set
