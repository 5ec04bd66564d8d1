import doctest

import pytest

import nozzlepath.checks
import nozzlepath.gcode.motion
import nozzlepath.paths.bead
import nozzlepath.paths.extrusion
import nozzlepath.sim.simulate

MODULES = [nozzlepath.paths.bead, nozzlepath.checks, nozzlepath.paths.extrusion, nozzlepath.sim.simulate,
           nozzlepath.gcode.motion]


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_doctests(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
