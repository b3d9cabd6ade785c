"""lmpflow: slow-compression studies of jammed frictional sphere packings with LAMMPS.

The flow is describe (:mod:`lmpflow.model`) -> resolve (:mod:`lmpflow.simulate.inputs`) ->
render (:mod:`lmpflow.deck`) -> simulate (:mod:`lmpflow.simulate`) -> files (:mod:`lmpflow.io`)
-> analyse (:mod:`lmpflow.post`) -> figures (:mod:`lmpflow.figures`); studies
(:mod:`lmpflow.studies`) and benchmarks (:mod:`lmpflow.bench`) drive it. Importing lmpflow does
not import LAMMPS.

The public API, what the notebooks and the tutorial use: describe a scene (:func:`load`, from
a file, a shipped name, TOML text or a mapping), look at its deck (:func:`render`), run it
(:func:`run`), read it back (:func:`series`, :func:`summary`, :func:`analyse`), look at the
contacts that changed (:func:`contact_changes`, :func:`export_changes`), run and tabulate a
study (:func:`study`, :func:`table`, :func:`figure`, :func:`reproduce`), and analyse a LAMMPS
dump made elsewhere (:func:`analyze_dump`, :func:`open_lammps` for a deck of one's own).
"""

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lmpflow.errors import ConfigError
from lmpflow.model.config import Scene
from lmpflow.version import __version__

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd

    from lmpflow.model.overrides import Overrides
    from lmpflow.post.analysis import RunAnalysis
    from lmpflow.simulate.runner import RunResult

__all__ = ["ConfigError", "Scene", "__version__", "analyse", "analyze_dump", "contact_changes",
           "export_changes", "figure", "load", "open_lammps", "render", "reproduce", "run",
           "series", "study", "summary", "table"]


def _raw_mapping(config: Mapping[str, Any], where: str) -> dict[str, Any]:
    """An unvalidated scene mapping laid over its ``base`` (a shipped name or a path, relative
    to the working folder), relative restart paths resolved against the working folder."""
    import copy

    from lmpflow.model import inherit
    from lmpflow.model.loading import read_raw

    raw = copy.deepcopy(dict(config))
    for s in raw.get("stages", []) if isinstance(raw.get("stages"), list) else []:
        if isinstance(s, dict) and isinstance(s.get("path"), str) and s["path"]:
            s["path"] = str(Path(s["path"]).resolve())
    if "base" not in raw:
        return raw
    ref = raw["base"]
    if not isinstance(ref, str) or not ref:
        from lmpflow.model.loading import builtin_configs

        raise ConfigError(f"{where}: base = {ref!r}: allowed: a shipped config name "
                          f"({', '.join(builtin_configs())}) or a path to a TOML file")
    try:
        base = read_raw(ref)
    except ConfigError as err:
        raise ConfigError(f"{where}: base = {ref!r}: {err}") from None
    return inherit.merge(base, raw, ref)


def _is_file(text: str) -> bool:
    try:
        return Path(text).is_file()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        return False


def load(config: "str | Path | Mapping[str, Any]", overrides: "Overrides | None" = None,
         preset: str | None = None) -> Scene:
    """A validated scene.

    Parameters
    ----------
    config
        A TOML (or scene JSON) file, a shipped name (``"default"``, ``"chapter"``, ...),
        TOML text (a string with a line break), or a mapping of the same keys as a file
        (``{"material": {...}, "particles": {...}, "stages": [{...}, ...]}``). A ``base``
        key (file, text or mapping) inherits from a shipped scene or a file and replaces,
        adds or removes stages by name (:mod:`lmpflow.model.inherit`); in text or a mapping
        a relative path is relative to the working folder.
    overrides
        ``KEY=VALUE`` strings or a ``{key: value}`` mapping (``"material.mu=0.3"``,
        ``{"stages.window.strain_rate": 1e-5}``), applied after the preset.
    preset
        A named set of rates and time step (``lmpflow info --preset NAME`` shows what it
        changes).

    Raises
    ------
    ConfigError
        Naming the key, its value and the allowed range; for a mapping that is not a table
        of keys, or TOML text that does not parse, naming that.
    """
    from lmpflow.model import config as model
    from lmpflow.model import presets
    from lmpflow.model.overrides import stage_names

    if isinstance(config, str) and "\n" in config and not _is_file(config):
        import tomllib

        try:
            config = tomllib.loads(config)
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"config text: not valid TOML: {err}") from None
        where = "config text"
    elif isinstance(config, Mapping):
        where = "config mapping"
    elif isinstance(config, (str, Path)):
        return model.load(config, overrides, preset)
    else:
        raise ConfigError(f"config = {type(config).__name__}: allowed: a TOML or JSON path, "
                          "a shipped name, TOML text, or a mapping of a scene's keys")
    raw = _raw_mapping(config, where)
    if preset is not None:
        raw = model.apply_overrides(raw, presets.overrides(preset, stage_names(raw),
                                                         presets.plain_stages(raw)))
    return model.from_dict(model.apply_overrides(raw, model.typed(overrides)))


def render(scene: Scene, plugin: str | None = None) -> str:
    """Deck text of a scene: nothing is started, compiled or written; the plugin's path is
    ``plugin``, else its cache path."""
    from lmpflow.deck.render import render_deck
    from lmpflow.simulate.inputs import resolve

    return render_deck(scene, resolve(scene, build=False, plugin_file=plugin)).text


def run(scene: Scene, out: str | Path, *, resume: bool = False,
        progress: bool = True) -> "RunResult":
    """Run a scene into the folder ``out``; returns the
    :class:`~lmpflow.simulate.runner.RunResult` (``out``, ``steps``, ``wall_seconds``)."""
    from lmpflow.simulate.runner import run as _run

    return _run(scene, str(out), resume=resume, progress=progress)


def series(run_dir: str | Path) -> "pd.DataFrame":
    """A run's samples, one row each, every observable a column (``step``, ``time``,
    ``stage``, ``branch``, ``phi``, ``p`` = P d / k_n, ``ek_ep``, ``z``, ``z_star``, ...: the
    HDF5 schema's ``/series``), as a pandas DataFrame.

    Raises
    ------
    DamagedFileError
        When the run's HDF5 file or its series is damaged (named).
    """
    from lmpflow.io.store import read_series

    return read_series(run_dir)


def summary(run_dir: str | Path, **kwargs: Any) -> dict:
    """The summary of a finished run: ``phi_J``, ``C_J`` with ``_err``, ``_estimator`` and
    ``_flag``, the state at p_z, and every estimator under ``estimators``
    (:func:`lmpflow.post.summary.summarize_run`: ``threshold``, ``p_z``, ``write``)."""
    from lmpflow.post.summary import summarize_run

    return summarize_run(run_dir, **kwargs)


def analyse(run_dir: str | Path, **kwargs: Any) -> "RunAnalysis":
    """The analysis the report draws of one run folder: its loading branch, window,
    transitions (``.transitions``: baseline and events), ``events`` with the contacts gained
    and lost across each, contact ``network`` per snapshot and ``summary``
    (:func:`lmpflow.post.analysis.analyse_run`)."""
    from lmpflow.post.analysis import analyse_run

    return analyse_run(run_dir, **kwargs)


def contact_changes(run_dir: str | Path, snap_a: int, snap_b: int
                    ) -> "tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]":
    """Between contact snapshots ``snap_a`` and ``snap_b`` (0-based) of a run: each
    particle's position (at B), radius, and the number of contacts it gained and lost.

    Raises
    ------
    ConfigError
        When the run's snapshots hold no positions (runs before lmpflow 0.2).
    """
    from lmpflow.io.export import changed_positions

    got = changed_positions(run_dir, snap_a, snap_b)
    if got is None:
        raise ConfigError(f"{run_dir}: its snapshots hold no positions (runs before lmpflow "
                          "0.2)")
    return got


def export_changes(run_dir: str | Path, snap_a: int, snap_b: int, path: str | Path) -> Path:
    """Write :func:`contact_changes` as a LAMMPS dump with ``gained`` and ``lost`` columns
    (for OVITO or ParaView) to ``path``; returns it
    (:func:`lmpflow.io.export.export_changes`)."""
    from lmpflow.io.export import export_changes as _export

    return _export(run_dir, snap_a, snap_b, path)


def analyze_dump(path: str | Path, *, kn: float, density: float, mu: float,
                 dt: float | None = None, rattler_min_contacts: int | None = None
                 ) -> "pd.DataFrame":
    """One row per frame of a LAMMPS custom dump made by any LAMMPS run (columns ``id radius
    x y z``, and ``vx vy vz`` for E_k): ``step``, ``time`` (with ``dt``), ``phi``, the elastic
    normal contact pressure ``p`` = P d / k_n, ``ek_ep``, ``z``, ``z_star``, ``n_rattlers``,
    contacts ``gained`` and ``lost`` since the previous frame (:mod:`lmpflow.io.dumps`).

    ``mu`` sets the rattler rule behind z* (as a scene's ``output.rattler_min_contacts``,
    which ``rattler_min_contacts`` overrides).
    """
    from lmpflow.io.dumps import analyze_dump as _analyze
    from lmpflow.model.config import rattler_rule

    return _analyze(path, kn=kn, density=density, dt=dt,
                    min_contacts=rattler_rule(mu, rattler_min_contacts))


def open_lammps(log: str | Path | None = None) -> Any:
    """A plain ``lammps`` object of the installed LAMMPS (its MPI library loaded first, which
    a bare ``from lammps import lammps`` lacks), printing nothing and logging to ``log`` (or
    nowhere): for decks of one's own, whose dumps :func:`analyze_dump` reads."""
    from lmpflow.simulate.session import open_lammps as _open

    return _open(log)


def study(spec: "str | Path | Mapping[str, Any]", out: str | Path | None = None, *,
          store: str | Path | None = None, progress: bool = True) -> list["RunAnalysis"]:
    """Run (or reuse) a sweep and analyse its finished branches; returns their
    :class:`~lmpflow.post.analysis.RunAnalysis` list (:func:`table` tabulates them).

    ``spec``: a shipped sweep name (``"tiny"``, ``"friction"``, ...), a sweep TOML path, or a
    mapping of the same keys (``{"name": ..., "base": "default", "set": [...], "axes":
    {"material.mu": [0.1, 1.0]}}``). ``out`` defaults to ``runs/NAME``; the runs live in
    ``store`` (default: ``store/`` beside ``out``) and are reused by later studies.
    """
    from lmpflow.post.analysis import analyse_run
    from lmpflow.studies import sweep
    from lmpflow.studies.spec import parse

    parsed = parse(dict(spec)) if isinstance(spec, Mapping) else sweep.load_spec(spec)
    plan = sweep.expand(parsed, out or f"runs/{parsed.name}", store)
    sweep.run_sweep(plan, progress=progress)
    return [analyse_run(f) for f in sweep.leaf_folders(plan.out)]


def table(analyses: "list[RunAnalysis]") -> "pd.DataFrame":
    """Table 12.2 of analysed runs (:func:`study`, :func:`analyse`): one row per run, sorted
    by mu: phi_J, C_J (each with ``_err`` and ``_estimator``), phi_z, E_k/E_p at p_z, the
    window's events, ``flags`` (why a number is not to be trusted), then every estimator
    (:func:`lmpflow.post.analysis.table`)."""
    from lmpflow.post.analysis import table as _table

    return _table(analyses)


def figure(name: str, analyses: "list[RunAnalysis]", path: str | Path) -> Path:
    """Draw chapter figure ``name`` (``fig12_1`` ... ``fig12_6``) of analysed runs to
    ``path`` (a PNG); returns it."""
    from lmpflow.figures.chapter import STUDY, draw

    if name not in STUDY or not name.startswith("fig"):
        raise ConfigError(f"figure {name!r}: unknown; allowed: "
                          f"{sorted(k for k in STUDY if k.startswith('fig'))}")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return Path(draw(name, analyses, Path(path)))


def reproduce(name: str, out: str | Path = "analysis/out") -> list:
    """Run (or reuse) the shipped study behind chapter figure or table ``name`` (fig12_1 ...
    fig12_6, table12_2) and write it into ``out``; returns the written paths."""
    from lmpflow.figures.chapter import STUDY, draw, write_table

    if name not in STUDY:
        raise ConfigError(f"figure {name!r}: unknown; allowed: {sorted(STUDY)}")
    analyses = study(STUDY[name])
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    if name == "table12_2":
        return list(write_table(analyses, folder))
    return [draw(name, analyses, folder / f"{name}.png")]
