"""The shipped ``inputs/`` folder: configs, presets, sweeps and deck templates."""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path


@cache
def inputs_dir() -> Path:
    """``inputs/`` inside the installed wheel, else beside the source tree (editable install)."""
    packaged = Path(str(resources.files("lmpflow"))) / "inputs"
    if packaged.is_dir():
        return packaged
    source = Path(__file__).resolve().parents[1] / "inputs"
    if source.is_dir():
        return source
    raise FileNotFoundError("lmpflow inputs/ folder not found (broken installation)")
