"""Stage 4, G-code: the writer (``write``, pure serialisation of a Toolpath), the reader (``read``, any
slicer's G-code to moves), printer profiles (``printer``, built-in ones in ``profiles/``) and the motion
model (``motion``: the firmware's print time and per-axis feed limits)."""
