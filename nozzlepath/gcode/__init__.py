"""Stage 4, G-code: the writer (``write``, pure serialisation of a Toolpath) and the reader (``read``, any
slicer's G-code to moves)."""
