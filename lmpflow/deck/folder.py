"""What a rendered deck reads beside it, written into its folder, so that the folder runs under
plain ``lmp`` (``cd FOLDER && lmp -in deck.lmp``) from anywhere: the gas of a ``generate``
scene (its data file) and the copy of the plugin that the deck loads (:func:`render.beside`).

The one module of :mod:`lmpflow.deck` that writes files: ``lmpflow run`` (the run folder) and
``lmpflow render -o`` (a deck and its files) both write through it. The names come from the
deck's :class:`~lmpflow.deck.render.Files`.

The plugin's copy is a copy, never a hard link to the cached build, and read-only (0444): a
file written into a run folder's copy (``cp other.so lmpflow_hooke.so`` opens it and
truncates it, and root ignores the missing write bit) changes that folder alone, never the
cache nor another folder. Each file is written under a temporary name beside it and renamed
into place, so that a reader (or a crash) sees the old file or the new one, never part of it.

``render -o`` writes into a folder a user may keep other files in: its target is checked
before any work (:func:`check_deck_target`), and a data file or plugin copy already beside it
with other content (a user's ``initial.data``) is refused, naming it, with nothing written
(:func:`write_beside`); one of the same content is replaced by its equal (an older
lmpflow's hard link to the cache by a copy).
"""

from __future__ import annotations

import contextlib
import filecmp
import os
import shutil
import tempfile
from pathlib import Path

from lmpflow.deck.render import Inputs
from lmpflow.errors import ConfigError
from lmpflow.model import generate
from lmpflow.model.config import Generate, Scene

READ_ONLY = 0o444
"""The mode of the plugin's copy beside a deck."""


def _copy_plugin(source: Path, tmp: Path) -> None:
    """A read-only copy of the built plugin ``source`` at ``tmp`` (a new inode, never a link)."""
    shutil.copyfile(source, tmp)
    os.chmod(tmp, READ_ONLY)


def install_plugin(inputs: Inputs, folder: Path) -> Path | None:
    """Put a read-only copy of the built plugin (``inputs.plugin``) into ``folder`` under the
    name the deck loads (``inputs.files.plugin``), replacing an older one atomically (a resumed
    run may load a rebuilt plugin; a hard link an older lmpflow made is unlinked, not written
    into). None where the deck loads no copy (pair granular, or a deck that names the plugin
    where it is)."""
    if inputs.plugin is None or inputs.files.plugin is None:
        return None
    target = Path(folder) / inputs.files.plugin
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        _copy_plugin(Path(inputs.plugin), tmp)
        os.replace(tmp, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    return target


def _made_folders(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing ancestors; the ones created, outermost first."""
    missing = []
    p = folder
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    made = []
    for q in reversed(missing):
        try:
            q.mkdir()
        except FileExistsError:
            continue
        made.append(q)
    return made


def check_deck_target(deck_path: str | Path, option: str = "-o") -> None:
    """ConfigError naming ``deck_path`` when a deck cannot be written there, before any work
    (nothing is created): a folder in its place, a file where its folder goes, or a folder
    that cannot be made or written (a probe: a temporary folder made and removed at once,
    which also finds what root cannot write). A path the file system cannot hold (a NUL byte,
    a long component) is :func:`lmpflow.io.output.check_file`'s, which the CLI calls first."""
    target = Path(os.path.abspath(deck_path))
    if target.exists() and not target.is_file():
        raise ConfigError(f"{option} {deck_path}: a folder, not a file: not replaced; "
                          "allowed: a file path (a new one, or a deck to replace)")
    folder = target.parent
    base = folder
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise ConfigError(f"{option} {deck_path}: {base} is a file, not a folder; nothing "
                          "written")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".lmpflow-probe-", dir=base))
        if base != folder:  # the first folder to make (/proc takes none)
            first = folder
            while first.parent != base:
                first = first.parent
            first.mkdir()
            first.rmdir()
    except OSError as err:
        raise ConfigError(f"{option} {deck_path}: cannot be written: nothing can be made in "
                          f"{base} ({err.strerror or err}); nothing written; allowed: a path "
                          "in a writable folder") from None


def _cannot_write(path: str | Path, err: OSError, option: str) -> ConfigError:
    where = f" ({err.filename})" if err.filename and str(err.filename) != str(path) else ""
    return ConfigError(f"{option} {path}: cannot be written: {err.strerror or err}{where}; "
                       "nothing written")


def _refuse_other(target: Path, tmp: Path, option: str) -> None:
    """ConfigError naming ``target`` when it exists with other content than ``tmp``'s."""
    if target.exists() and not filecmp.cmp(target, tmp, shallow=False):
        raise ConfigError(f"{option}: {target} exists with other content than this deck's: "
                          "not replaced; nothing written; allowed: another folder for the "
                          f"deck, or remove {target.name} first")


def write_beside(deck_path: Path, text: str, scene: Scene, inputs: Inputs,
                 option: str = "-o") -> list[Path]:
    """Write the deck ``text`` to ``deck_path`` and, beside it, the files it reads (the gas and
    a read-only copy of the plugin, where it has them); the paths written, the deck first.

    All or nothing: every file is written under a temporary name of this process beside it
    (``.NAME.<pid>.tmp``) and renamed into place once all are written (an existing deck is
    replaced, and so is a data file or plugin copy of the same content). On any error
    the temporary files, and the folders made for them, are removed.

    Raises
    ------
    ConfigError
        ``deck_path`` cannot be written (:func:`check_deck_target`), a folder stands where one
        of the files goes, or a data file or plugin copy beside it holds other content than
        this deck's (a user's file: named, and nothing is written).
    """
    check_deck_target(deck_path, option)
    deck_path = Path(os.path.abspath(deck_path))
    folder = deck_path.parent
    first = scene.stages[0]
    data = folder / inputs.files.data if isinstance(first, Generate) else None
    plugin = inputs.plugin
    copy = folder / inputs.files.plugin if plugin and inputs.files.plugin else None
    written = [deck_path] + [p for p in (data, copy) if p is not None]
    for p in written[1:]:
        if p.exists() and not p.is_file():
            raise ConfigError(f"{option}: {p} is a folder where the deck's {p.name} goes: "
                              "not replaced; nothing written")
    tmps = {p: p.with_name(f".{p.name}.{os.getpid()}.tmp") for p in written}
    made: list[Path] = []
    try:
        made = _made_folders(folder)
        tmps[deck_path].write_text(text)
        if data is not None and isinstance(first, Generate):
            generate.write_data(generate.gas(scene.particles, first), scene.material.density,
                                tmps[data])
        if copy is not None and plugin is not None:
            _copy_plugin(Path(plugin), tmps[copy])
        for p in written[1:]:
            _refuse_other(p, tmps[p], option)
        for p in reversed(written):  # the deck last: it appears with what it reads
            os.replace(tmps[p], p)
    except BaseException as err:
        for tmp in tmps.values():
            with contextlib.suppress(OSError):
                tmp.unlink()
        for q in reversed(made):
            with contextlib.suppress(OSError):
                q.rmdir()
        if isinstance(err, OSError):
            raise _cannot_write(deck_path, err, option) from None
        raise
    return written
