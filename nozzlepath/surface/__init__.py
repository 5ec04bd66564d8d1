"""Stage 1, the design surface: Z-maps (``zmap``), their STL solids (``stl``), every input file (``load``)."""
