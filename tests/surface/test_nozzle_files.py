"""Hostile nozzle files and flags: bounded size, no overflow or recursion tracebacks, bounded echo, refusals
naming the flag the user typed."""

import json

import pytest

from nozzlepath.cli import main
from nozzlepath.cspace.nozzle import MAX_NOZZLE_FILE_BYTES, load_nozzle
from nozzlepath.errors import NozzleError


@pytest.mark.parametrize("suffix, text", [(".json", '{"half_angle": 1' + "0" * 400 + "}"),
                                          (".toml", "half_angle = 1" + "0" * 400 + "\n")])
def test_integer_beyond_floating_point(tmp_path, suffix, text):
    path = tmp_path / f"n{suffix}"
    path.write_text(text)
    with pytest.raises(NozzleError, match=r"nozzle file .*half_angle .* must be finite, got an integer of about 401"):
        load_nozzle(path)


@pytest.mark.parametrize("suffix, text", [(".json", "[" * 100_000 + "]" * 100_000),
                                          (".toml", "a = " + "[" * 100_000 + "]" * 100_000 + "\n")])
def test_deep_nesting(tmp_path, suffix, text):
    path = tmp_path / f"n{suffix}"
    path.write_text(text)
    with pytest.raises(NozzleError, match="cannot parse nozzle file"):
        load_nozzle(path)


def test_file_size_bounded_and_echo_bounded(tmp_path):
    path = tmp_path / "big.json"
    path.write_text(json.dumps({"half_angle": "x" * (MAX_NOZZLE_FILE_BYTES + 10)}))
    with pytest.raises(NozzleError, match="too large") as exc:
        load_nozzle(path)
    assert len(str(exc.value)) < 400
    path.write_text(json.dumps({"half_angle": "x" * 500_000, "y" * 100_000: 1, **{f"k{i}": 1 for i in range(50)}}))
    with pytest.raises(NozzleError) as exc:
        load_nozzle(path)
    assert len(str(exc.value)) < 1000 and "more" in str(exc.value)
    del_unknown = json.dumps({"half_angle": "x" * 500_000})
    path.write_text(del_unknown)
    with pytest.raises(NozzleError, match=r"half_angle .* must be a number, got 'xxx.*\(500002 characters\)"):
        load_nozzle(path)


@pytest.mark.parametrize("flags, named", [(["--tip-diameter", "-1"], "--tip-diameter: tip_diameter"),
                                          (["--half-angle", "nan"], "--half-angle: half_angle"),
                                          (["--block", "20x16"], "--block: a heater block"),
                                          (["--block-offset", "1,x"], "--block-offset: block_offset"),
                                          (["--filament-diameter", "0"], "--filament-diameter: filament_diameter")])
def test_refusals_name_the_flag(tmp_path, shared, capsys, flags, named):
    import numpy as np

    np.save(tmp_path / "a.npy", shared("dome")[::8, ::8])
    assert main(["check", str(tmp_path / "a.npy"), *flags]) == 2
    assert named in capsys.readouterr().err


def test_file_refusal_names_the_file(tmp_path, shared, capsys):
    import numpy as np

    np.save(tmp_path / "a.npy", shared("dome")[::8, ::8])
    (tmp_path / "n.toml").write_text("tip_diameter = -1\n")
    assert main(["check", str(tmp_path / "a.npy"), "--nozzle", str(tmp_path / "n.toml")]) == 2
    assert f"nozzle file {tmp_path / 'n.toml'}: tip_diameter" in capsys.readouterr().err
