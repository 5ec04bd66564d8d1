"""The public API at the top of the package: every advertised name resolves, lazily, to the stage's object."""

import importlib
import subprocess
import sys

import pytest

import nozzlepath


@pytest.mark.parametrize("name", sorted(nozzlepath._API))
def test_public_name_is_the_deep_object(name):
    module = importlib.import_module(nozzlepath._API[name], "nozzlepath")
    assert getattr(nozzlepath, name) is getattr(module, name)
    assert name in nozzlepath.__all__


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'no_such_thing'"):
        nozzlepath.no_such_thing  # noqa: B018


def test_import_compiles_nothing():
    code = "import sys, nozzlepath; assert 'numba' not in sys.modules, 'numba imported'; " \
           "from nozzlepath import Nozzle; assert 'numba' not in sys.modules"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_readme_example_imports():
    from nozzlepath import (  # noqa: F401
        MachineParams,
        Nozzle,
        PlanParams,
        check_printability,
        load_surface,
        nl_surface,
        plan,
        read_gcode,
        simulate,
        write_gcode,
    )
