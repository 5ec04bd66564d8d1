import doctest

import pytest

import nozzlepath.bead
import nozzlepath.checks
import nozzlepath.extrusion
import nozzlepath.simulate

MODULES = [nozzlepath.bead, nozzlepath.checks, nozzlepath.extrusion, nozzlepath.simulate]


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_doctests(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
