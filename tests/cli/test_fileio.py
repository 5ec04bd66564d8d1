"""Output safety (nozzlepath.fileio): no output over an input, several outputs as a set, leftovers cleaned,
bounded input reads."""

import errno
import os
import signal
import subprocess
import sys
import time

import pytest

from nozzlepath import fileio
from nozzlepath.errors import InputError, OutputError


def test_output_over_input_refused_in_every_spelling(tmp_path, monkeypatch):
    src = tmp_path / "a.npy"
    src.write_bytes(b"data")
    (tmp_path / "link.npy").symlink_to(src)
    os.link(src, tmp_path / "hard.npy")
    monkeypatch.chdir(tmp_path)
    for spelling in ("a.npy", "./a.npy", str(src), "sub/../a.npy", "link.npy", "hard.npy"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        with pytest.raises(OutputError, match=r"-o .* is an input of this call \(SURFACE"):
            fileio.check_outputs({"SURFACE": "a.npy"}, {"-o": spelling})
        with pytest.raises(OutputError):
            fileio.write_outputs({"SURFACE": "a.npy"}, {"-o": (spelling, b"new")})
    assert src.read_bytes() == b"data"


def test_two_outputs_on_one_file_refused(tmp_path):
    with pytest.raises(OutputError, match="another output"):
        fileio.check_outputs({}, {"--json": tmp_path / "x", "--plot": str(tmp_path / "x")})


def test_outputs_written_as_a_set_or_not_at_all(tmp_path, monkeypatch):
    a, b = tmp_path / "a.gcode", tmp_path / "b.json"
    a.write_bytes(b"old")
    real_write = os.write
    calls = []

    def full_disk(fd, data):
        calls.append(fd)
        if len(calls) > 1:  # the second file hits a full disk
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(fileio.os, "write", full_disk)
    with pytest.raises(OutputError, match=r"cannot write --json .*b.json: No space left on device"):
        fileio.write_outputs({}, {"-o": (a, b"new gcode"), "--json": (b, b"{}")})
    assert a.read_bytes() == b"old" and not b.exists()
    assert sorted(os.listdir(tmp_path)) == ["a.gcode"]  # no temporary left
    monkeypatch.setattr(fileio.os, "write", real_write)
    fileio.write_outputs({}, {"-o": (a, b"new gcode"), "--json": (b, b"{}"), "--plot": None})
    assert a.read_bytes() == b"new gcode" and b.read_bytes() == b"{}"


def test_folder_as_output_refused_before_any_write(tmp_path):
    (tmp_path / "d.json").mkdir()
    with pytest.raises(OutputError, match="folder"):
        fileio.write_outputs({}, {"-o": (tmp_path / "a.gcode", b"x"), "--json": (tmp_path / "d.json", b"{}")})
    assert sorted(os.listdir(tmp_path)) == ["d.json"]


def test_symlinked_output_replaced_not_written_through(tmp_path):
    target = tmp_path / "elsewhere.txt"
    target.write_bytes(b"keep")
    (tmp_path / "out.gcode").symlink_to(target)
    fileio.write_outputs({}, {"-o": (tmp_path / "out.gcode", b"new")})
    assert target.read_bytes() == b"keep" and (tmp_path / "out.gcode").read_bytes() == b"new"
    assert not (tmp_path / "out.gcode").is_symlink()


_KILLED_WRITER = """
import os, sys, time
from nozzlepath import fileio
os.replace = lambda *a: (open(sys.argv[2], "w").close(), time.sleep(60))
fileio.write_outputs({}, {"-o": (sys.argv[1], b"x" * 5_000_000)})
"""


def test_leftover_of_a_killed_writer_is_cleaned_by_the_next_call(tmp_path, monkeypatch):
    target, ready = tmp_path / "big.gcode", tmp_path / "ready"
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(target), str(ready)])
    try:
        for _ in range(600):
            if ready.exists():
                break
            time.sleep(0.05)
        leftovers = [n for n in os.listdir(tmp_path) if fileio.TMP_MARK in n]
        assert len(leftovers) == 1 and leftovers[0].startswith(".big.gcode")
        # While its writer lives, the temporary is locked and kept, however old.
        monkeypatch.setattr(fileio, "STALE_TMP_S", 0.0)
        fileio.write_outputs({}, {"-o": (tmp_path / "big.gcode", b"mine")})
        assert leftovers[0] in os.listdir(tmp_path)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    fileio.write_outputs({}, {"-o": (target, b"again")})
    assert sorted(os.listdir(tmp_path)) == ["big.gcode", "ready"] and target.read_bytes() == b"again"


def test_fresh_unlocked_temporary_is_kept(tmp_path):
    fresh = tmp_path / (".x.json" + fileio.TMP_MARK + "abc")
    fresh.write_bytes(b"")
    assert fileio.clean_stale_temporaries(str(tmp_path)) == 0 and fresh.exists()
    old = time.time() - 10
    os.utime(fresh, (old, old))
    assert fileio.clean_stale_temporaries(str(tmp_path)) == 1 and not fresh.exists()


def test_read_input_bounded(tmp_path, monkeypatch):
    big = tmp_path / "big.gcode"
    big.write_bytes(b"G1 X1\n" * 1000)
    assert len(fileio.read_input(big, "G-code file", InputError, max_bytes=6000)) == 6000
    with pytest.raises(InputError, match=r"too large .* NOZZLEPATH_MAX_INPUT_MB"):
        fileio.read_input(big, "G-code file", InputError, max_bytes=5999)
    monkeypatch.setenv("NOZZLEPATH_MAX_INPUT_MB", "0.001")
    with pytest.raises(InputError, match="more than the limit of 0.001 MiB"):
        fileio.read_input(big, "G-code file", InputError)
    monkeypatch.setenv("NOZZLEPATH_MAX_INPUT_MB", "lots")
    with pytest.raises(InputError, match="NOZZLEPATH_MAX_INPUT_MB must be"):
        fileio.read_input(big, "G-code file", InputError)


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_devices_refused_at_once(device):
    with pytest.raises(InputError, match="not a regular file"):
        fileio.read_input(device, "nozzle file", InputError)


def test_folder_input_refused(tmp_path):
    with pytest.raises(InputError, match="cannot read G-code file"):
        fileio.read_input(tmp_path, "G-code file", InputError)
