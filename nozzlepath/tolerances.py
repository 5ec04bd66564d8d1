"""The numerical slacks, in one place: each guards one comparison of computed floats against a bound.

None is a physical tolerance (those are parameters: ``tol_mm``, ``clearance_mm``); each is many orders of
magnitude below anything a printer resolves, and exists so that a value exactly on a bound, up to float
rounding, lands on the intended side.
"""

#: Nozzle footprints are closed: squared distances (grid units squared) within this of a rim are inside,
#: so samples exactly on a rim (3-4-5 offsets, whole-multiple radii) are in on every code path.
FOOTPRINT_EPS = 1e-9
#: A point this far (grid spacings) outside the grid's last node still lies on the grid.
GRID_EDGE_EPS = 1e-9
#: Points this close (mm) outside a bead's edge still count as on it, so that grid nodes exactly on an edge
#: (beads at spacing w whose edges meet on a node) are covered whatever the rounding.
BEAD_EDGE_EPS_MM = 1e-9
#: Pass ends are pulled this far (mm) inwards so that they lie inside a material cell, not on its edge.
PASS_END_INSET_MM = 1e-9
#: Lengths (mm) closer than this are equal: the remaining length of a pass, the last pick position, a
#: pick schedule's breakpoint reached by a float sum of spacings, the interior margin of the simulator.
LENGTH_EPS_MM = 1e-9
#: A pass this close (mm) to the part's far edge is the last: the next is placed on the edge itself.
PICK_SNAP_MM = 1e-6
#: Diameters (mm) closer than this are equal (a body exactly as wide as the cone's top is allowed).
DIAMETER_EPS_MM = 1e-12
#: Relative slack of a computed value against its bound (bead height <= width, bead area <= its maximum,
#: a sample within the cone's radius, a body at least as wide as the cone's top; the step rule's floor).
REL_EPS = 1e-12
#: Direction cosines below this are zero (a feed parallel to a grid axis crosses no lines of the other).
PARALLEL_EPS = 1e-12
#: Parameter intervals (units of a segment's length) shorter than this are empty.
INTERVAL_EPS = 1e-12
#: Z in G-code is rounded up to 0.001 mm; a value within this many thousandths above a multiple keeps it.
ZROUND_SLACK = 1e-6
#: An arc's radius may fall short of half its chord by this relative amount (the endpoints' rounding).
ARC_RADIUS_REL_EPS = 1e-9
#: Arc sweeps (rad) within this of zero are full circles.
ARC_SWEEP_EPS_RAD = 1e-12
