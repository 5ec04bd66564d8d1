"""Stage 3, toolpaths: the raster frame (``raster``), the paper's XY-parallel planner (``planner``), its
data types (``toolpath``), travels (``travel``), extrusion (``extrusion``) and the bead model (``bead``)."""
