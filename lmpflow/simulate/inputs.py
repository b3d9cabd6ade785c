"""What a deck needs from outside its scene: the engine, the plugin's path, the volumes, the
names of the run folder's files.

The resolve step, after describing (:mod:`lmpflow.model`, whose validation reads no file) and
before rendering (:func:`lmpflow.deck.render.render_deck` is a pure function of a
:class:`~lmpflow.model.config.Scene` and an :class:`Inputs`), and the only I/O between them: it
reads the sidecars of the restart files a scene names (the volume fraction each starts from,
against which the scene's protocol is checked again, which engine wrote it, its solid volume
and protocol origin), and finds or builds the ``lmpflow/hooke`` plugin.
"""

from __future__ import annotations

from pathlib import Path

from lmpflow.deck.render import ENGINES, Files, Inputs
from lmpflow.errors import ConfigError, DamagedFileError
from lmpflow.io.folder import DATA, DUMP, checkpoint
from lmpflow.io.runstate import restart_metadata
from lmpflow.model import generate
from lmpflow.model.config import Checkpoint, Generate, Restart, Scene, with_restart_phi
from lmpflow.simulate import plugin, session


def check_restarts(scene: Scene) -> Scene:
    """``scene`` checked against the restart files it reads: each must carry lmpflow's sidecar,
    and the protocol is validated again from the volume fraction each holds
    (:func:`lmpflow.model.config.with_restart_phi`). ConfigError naming the stage's key."""
    phis = {}
    for s in scene.stages:
        if isinstance(s, Restart) and s.path is not None:
            if not Path(s.path).is_file():
                raise ConfigError(f"invalid config:\n  stages.{s.name}.path = {s.path!r}: no "
                                  "such file; allowed: a restart file written by lmpflow")
            try:
                phis[s.name] = float(restart_metadata(s.path)["phi"])
            except (FileNotFoundError, DamagedFileError) as err:
                raise ConfigError(f"invalid config:\n  stages.{s.name}.path = {s.path!r}: {err}; "
                                  "allowed: a restart file written by lmpflow") from None
    return with_restart_phi(scene, phis) if phis else scene


def written_by(path: str | Path) -> str:
    """``lmpflow`` or ``granular``: the engine that wrote a restart file, from its sidecar
    (sidecars from before the plugin carry no name: pair granular)."""
    return ENGINES[restart_metadata(str(path)).get("pair_style", "granular")]


def engine(scene: Scene) -> str:
    """The ``integration.pair`` a scene runs with: ``auto`` continues a restart file with the
    engine that wrote it (each engine keeps the tangential springs its own way) and otherwise
    means the plugin where it builds."""
    first = scene.stages[0]
    if scene.integration.pair == "auto" and isinstance(first, Restart) and first.path:
        return written_by(first.path)
    return scene.integration.pair


def refuse_crossover(where: str, path: str | Path, used: str) -> str:
    """The engine that wrote ``path``; ConfigError if it is not ``used`` (springs lost)."""
    written = written_by(path)
    if written != used:
        raise ConfigError(f"{where} = {str(path)!r}: written with integration.pair = "
                          f"{written!r}, this scene uses {used!r}, and the tangential springs "
                          f"would be lost; allowed: integration.pair = {written!r} or 'auto'")
    return written


def volumes(scene: Scene) -> tuple[float, float]:
    """(vsolid, v0): from the particles for a generated packing, else the restart's sidecar."""
    first = scene.stages[0]
    if isinstance(first, Generate):
        vsolid = generate.solid_volume(generate.radii(scene.particles))
        return vsolid, vsolid / first.phi
    assert isinstance(first, Restart)  # a scene starts with generate or restart
    meta = restart_metadata(first.path or "")
    try:
        return float(meta["vsolid"]), float(meta["v0"])
    except (KeyError, TypeError, ValueError):
        raise DamagedFileError(f"{first.path}: its metadata (.json beside it) lacks the "
                               "numbers vsolid and v0") from None


def plugin_path(choice: str, build: bool = True) -> str | None:
    """The plugin a deck loads for ``integration.pair = choice`` (None: pair granular).

    With ``build`` the plugin is compiled if needed (:func:`lmpflow.simulate.plugin.resolve`: 'auto'
    falls back to granular where it cannot be built); without, its cache path is named but
    nothing is compiled or written ('auto' means the plugin wherever a compiler exists)."""
    if choice == "granular":
        return None
    if build:
        return plugin.resolve(choice)
    try:
        return str(plugin.expected_path())
    except plugin.PluginError:
        if choice == "lmpflow":
            raise
        return None


def files(scene: Scene) -> Files:
    """The run folder's files the deck of ``scene`` names (:mod:`lmpflow.io.folder`)."""
    return Files(DATA, DUMP, {s.name: checkpoint(s.name) for s in scene.stages
                              if isinstance(s, Checkpoint)})


def resolve(scene: Scene, *, build: bool = True, plugin_file: str | None = None,
            ranks: int | None = None) -> Inputs:
    """The :class:`Inputs` of ``scene``: engine (``auto`` resolved), plugin path
    (``plugin_file`` if given, else found or built, see :func:`plugin_path`), volumes, MPI
    ranks (``ranks``, else this process's MPI world), the run folder's files (:func:`files`);
    ConfigError if a restart file lacks lmpflow's sidecar, contradicts the protocol
    (:func:`check_restarts`) or was written by the other engine."""
    check_restarts(scene)
    choice = engine(scene)
    if plugin_file is not None:
        path = None if choice == "granular" else plugin_file
    else:
        path = plugin_path(choice, build)
    used = "granular" if path is None else "lmpflow"
    for stage in scene.stages:
        if isinstance(stage, Restart) and stage.path:
            refuse_crossover(f"stages.{stage.name}.path", stage.path, used)
    return Inputs(used, path, *volumes(scene), ranks=ranks or session.world_size(),
                  files=files(scene))


def resumed_scene(scene: Scene, restart: str | Path) -> Scene:
    """The scene a killed run continues with from ``restart``: ``auto`` becomes the engine
    that wrote it (a run that fell back to pair granular stays on it); a different explicit
    engine is refused."""
    if scene.integration.pair == "auto":
        pair = written_by(restart)
    else:
        pair = refuse_crossover("integration.pair: resume checkpoint", restart,
                                scene.integration.pair)
    return scene.model_copy(update={"integration": scene.integration.model_copy(
        update={"pair": pair})})
