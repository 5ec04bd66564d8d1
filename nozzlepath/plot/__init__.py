"""Figures for the CLI's ``--plot``: printability gaps (``check``), toolpaths (``plan``), error maps
(``simulate``). matplotlib is imported here only."""
