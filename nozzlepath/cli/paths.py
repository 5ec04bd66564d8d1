"""Output-path checks made before any work, so a bad path never leaves a partial file."""

from __future__ import annotations

import os

from ..errors import ParameterError


def require_suffix(path, suffix: str, flag: str) -> None:
    """ParameterError unless ``path`` is None or ends with ``suffix`` in an existing folder and is not a folder."""
    if path is None:
        return
    if not path.lower().endswith(suffix):
        raise ParameterError(f"{flag} must name a {suffix} file, got {path}")
    if os.path.isdir(path):
        raise ParameterError(f"{flag}: {path} is a folder, not a {suffix} file")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ParameterError(f"{flag}: folder {folder} does not exist")
