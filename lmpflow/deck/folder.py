"""What a rendered deck reads beside it, written into its folder, so that the folder runs under
plain ``lmp`` (``cd FOLDER && lmp -in deck.lmp``) from anywhere: the gas of a ``generate``
scene (its data file) and the copy of the plugin that the deck loads (:func:`render.beside`).

The one module of :mod:`lmpflow.deck` that writes files: ``lmpflow run`` (the run folder) and
``lmpflow render -o`` (a deck and its files) both write through it. The names come from the
deck's :class:`~lmpflow.deck.render.Files`.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path

from lmpflow.deck.render import Inputs
from lmpflow.model import generate
from lmpflow.model.config import Generate, Scene


def install_plugin(inputs: Inputs, folder: Path) -> Path | None:
    """Put the built plugin (``inputs.plugin``) into ``folder`` under the name the deck loads
    (``inputs.files.plugin``): a hard link where the two are on one file system, else a copy,
    replacing an older one atomically (a resumed run may load a rebuilt plugin). None where the
    deck loads no copy (pair granular, or a deck that names the plugin where it is)."""
    if inputs.plugin is None or inputs.files.plugin is None:
        return None
    target = Path(folder) / inputs.files.plugin
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        os.link(inputs.plugin, tmp)
    except OSError:
        shutil.copy2(inputs.plugin, tmp)
    try:
        os.replace(tmp, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    return target


def write_gas(scene: Scene, inputs: Inputs, folder: Path, progress: bool = False) -> Path | None:
    """The data file a ``generate`` scene's deck reads (``inputs.files.data``), in ``folder``:
    the gas :func:`lmpflow.model.generate.gas` makes of the scene's particles (the run's own,
    for its seed). None for a scene that starts from a restart file."""
    first = scene.stages[0]
    if not isinstance(first, Generate):
        return None
    path = Path(folder) / inputs.files.data
    generate.write_data(generate.gas(scene.particles, first, progress=progress),
                        scene.material.density, path)
    return path


def write_beside(deck_path: Path, text: str, scene: Scene, inputs: Inputs) -> list[Path]:
    """Write the deck ``text`` to ``deck_path`` and, beside it, the files it reads (the gas and
    the plugin's copy, where it has them); the paths written, the deck first."""
    deck_path = Path(deck_path)
    folder = deck_path.parent
    folder.mkdir(parents=True, exist_ok=True)
    deck_path.write_text(text)
    written = [deck_path]
    for path in (write_gas(scene, inputs, folder), install_plugin(inputs, folder)):
        if path is not None:
            written.append(path)
    return written
