"""Ctrl-C: every verb and ``python -m optim.tune``, sent SIGINT as real processes at several points of their
run, print one line ``nozzlepath: interrupted`` on stderr, no traceback, exit 130 and leave no output file.

The points are found, not timed: the child writes a marker file when it starts, or when it opens a given
input (an audit hook), and the parent sends SIGINT once it sees the marker (plus a delay for the later
points). The inputs are large enough that the work lasts well beyond the last point.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import types

import numpy as np
import pytest
from conftest import EXAMPLES

# argv: marker path, what writes the marker (the name of an input file as it is opened, or import:MODULE as
# the module starts loading), the module to run, its argv.
CHILD = textwrap.dedent("""
    import os, runpy, sys
    marker, watched, module = sys.argv[1:4]
    def mark():
        with open(marker + ".tmp", "w"):
            pass
        os.rename(marker + ".tmp", marker)
    def hook(event, args):
        if os.path.exists(marker) or event not in ("open", "import") or not isinstance(args[0], str):
            return
        if (event == "open" and os.path.basename(args[0]) == watched) or f"import:{args[0]}" == watched:
            mark()
    sys.addaudithook(hook)
    sys.argv = [module, *sys.argv[4:]]
    runpy.run_module(module, run_name="__main__", alter_sys=True)
""")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("interrupt")
    wave = np.load(os.path.join(EXAMPLES, "wave.npy"))
    np.save(folder / "big.npy", np.tile(wave, (2, 2)))  # 802 x 802 nodes: nl_surface takes seconds
    np.save(folder / "dome.npy", np.load(os.path.join(EXAMPLES, "dome.npy"))[::2, ::2])
    with open(os.path.join(EXAMPLES, "dome.stl"), "rb") as src:
        (folder / "dome.stl").write_bytes(src.read())
    lines = ["G21", "G90", "M82", "G92 E0", "G0 X0 Y0 Z1.2 F6000"]
    e = 0.0
    for k in range(40000):  # a long zigzag over the dome: seconds of simulation
        y = 0.05 * (k % 800)
        e += 0.2
        lines.append(f"G1 X{40 * ((k // 800) % 2):.1f} Y{y:.2f} Z2.4 E{e:.3f} F1200")
    (folder / "long.gcode").write_text("\n".join(lines) + "\n")
    return folder


def _interrupted(cwd, module, argv, watched, delay_s, preexec_fn=None):
    marker = cwd / "marker"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(marker), watched, module, *argv], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)), preexec_fn=preexec_fn)
    try:
        while not marker.exists() and proc.poll() is None:
            time.sleep(0.005)
        time.sleep(delay_s)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    marker.unlink(missing_ok=True)
    return proc.returncode, out, err


VERBS = {
    "zmap": ("nozzlepath", ["zmap", "dome.stl", "--spacing", "0.01", "-o", "out.npz"], "dome.stl"),  # 16 M nodes
    "ito": ("nozzlepath", ["ito", "big.npy", "-o", "out.npy"], "big.npy"),
    "check": ("nozzlepath", ["check", "big.npy", "--json", "out.json"], "big.npy"),
    "plan": ("nozzlepath", ["plan", "big.npy", "-o", "out.gcode", "--json", "out.json", "--quiet"], "big.npy"),
    "slice": ("nozzlepath", ["slice", "dome.npy", "--spacing", "0.2", "-o", "out.gcode", "--json", "out.json",
                             "--quiet"], "dome.npy"),
    "simulate": ("nozzlepath", ["simulate", "long.gcode", "--surface", "big.npy", "--json", "out.json",
                                "--heightmap", "out.npy", "--quiet"], "long.gcode"),
    "optim.tune": ("optim.tune", ["big.npy", "--allow-unprintable", "--json", "out.json", "--quiet"], "big.npy"),
}
# (name, watch the input?, delay after the marker in s): at start-up (as the CLI and the verb's modules load; a
# Ctrl-C before Python has loaded the nozzlepath package is Python's own), as the input is opened, mid-work.
POINTS = [("start-up", False, 0.0), ("input opened", True, 0.0), ("mid-work", True, 0.8)]
CASES = [(verb, *point) for verb in VERBS for point in POINTS]
# The module whose import marks the start-up point: optim.tune loads nozzlepath.cli only in main(), after its own
# imports (numba among them, through nlsurface): its mark is the import of nlsurface, before numba loads.
STARTUP_MARK = {"optim.tune": "import:nozzlepath.cspace.nlsurface"}
CASES.append(("slice", "later", True, 3.0))


@pytest.mark.parametrize("verb, point, watch, delay_s", CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_ctrl_c_says_interrupted_exits_130_and_leaves_no_output(inputs, verb, point, watch, delay_s):
    module, argv, watched = VERBS[verb]
    before = sorted(os.listdir(inputs))
    for _ in range(5):  # a machine fast enough to finish before the delay: the signal came after the work
        mark = watched if watch else STARTUP_MARK.get(verb, "import:nozzlepath.cli")
        code, out, err = _interrupted(inputs, module, argv, mark, delay_s)
        if code == 130 or delay_s == 0.0:
            break
        for name in set(os.listdir(inputs)) - set(before):  # that run's outputs, whole; try again sooner
            os.unlink(inputs / name)
        delay_s /= 2
    assert code == 130, (out, err)
    assert "Traceback" not in err
    assert err.splitlines()[-1] == "nozzlepath: interrupted" and err.count("interrupted") == 1
    assert sorted(os.listdir(inputs)) == before  # no output, no temporary


def test_a_ctrl_c_a_library_swallowed_still_writes_nothing_and_exits_130(tmp_path, capsys):
    """numba's compiler calls back into Python through ctypes, which prints a KeyboardInterrupt raised there and
    goes on (seen in a check interrupted while a kernel compiled): the handler remembers the Ctrl-C."""
    from nozzlepath.cli.common import run_guarded
    from nozzlepath.fileio import write_outputs

    def verb(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # the handler runs here
        except KeyboardInterrupt as exc:  # swallowed, as a ctypes callback does, which reports it as unraisable
            sys.unraisablehook(types.SimpleNamespace(exc_type=KeyboardInterrupt, exc_value=exc,
                                                     exc_traceback=None, err_msg=None, object=None))
        write_outputs({}, {"-o": (str(tmp_path / "o.gcode"), b"g"), "--json": (str(tmp_path / "o.json"), b"j")})
        return 0

    assert run_guarded(verb, None) == 130
    assert capsys.readouterr().err == "nozzlepath: interrupted\n"
    assert os.listdir(tmp_path) == []
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back


def test_a_ctrl_c_swallowed_after_the_outputs_still_exits_130(capsys):
    from nozzlepath.cli.common import run_guarded

    def verb(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        return 3

    assert run_guarded(verb, None) == 130
    assert capsys.readouterr().err == "nozzlepath: interrupted\n"
    from nozzlepath.fileio import INTERRUPTED

    assert not INTERRUPTED.is_set()  # taken by that call, not left for the next one


def test_a_verb_started_with_sigint_blocked_still_answers_ctrl_c(inputs):
    """A parent that left SIGINT blocked (a test runner, a job system) passes its mask to the child: the verb
    unblocks it, so Ctrl-C still ends it with 130."""
    module, argv, watched = VERBS["plan"]
    code, _, err = _interrupted(inputs, module, argv, watched, 0.8,
                                preexec_fn=lambda: signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}))
    assert code == 130, err
    assert err.splitlines()[-1] == "nozzlepath: interrupted"
