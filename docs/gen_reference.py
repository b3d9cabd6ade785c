"""Write the documentation site's reference pages from the code itself.

``docs/guide/reference/config.md``: every key of a scene file (the pydantic models of
:mod:`lmpflow.model.config`: type, default, allowed range, the field's own description) and of
a sweep file (:mod:`lmpflow.studies.spec`). ``docs/guide/reference/hdf5.md``: the layout of
``observables.h5``, every series column of :data:`lmpflow.io.schema.COLUMNS` with its stored
type, and the snapshot datasets of :mod:`lmpflow.io.store`. ``run-folder.md``: the files of a
run folder, as :mod:`lmpflow.io.folder` lists them.

The descriptions come from the code; what the code does not say (what a column means, where
a bound was measured) is in the tables below, keyed by the code's own names, and
``tests/test_docs.py`` fails when a key of these tables is not in the code or a field or column
of the code has no text. The docs build (``mkdocs build --strict``, ``make docs``) runs this
through ``docs/hooks.py`` and fails when a committed page differs from what it writes.

Usage: ``python docs/gen_reference.py [--check]`` (``--check``: exit 1 if a page is stale).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import types
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "guide" / "reference"

#: What a scene key's own description does not say (measurements, LAMMPS commands, links).
#: Keys are dotted scene keys; ``stages.TYPE.KEY`` for stage keys.
NOTES: dict[str, str] = {
    "name": "run name (default folder `runs/NAME`)",
    "material.kn": "in m_u/t_u² (Table 12.1: 1e5 = 1e4 kg/s²)",
    "material.mu": "0: no tangential history is kept (no history fix, no tangential term)",
    "material.gamma_n": "LAMMPS `damping velocity` (the default `viscoelastic` would not "
                        "be constant)",
    "material.gammat_over_gamman": "LAMMPS tangential `x_gamma_t`",
    "material.gammab_over_gamman": "f = −γ_b v (`fix viscous`)",
    "material.gammabr_over_gamman": "τ = −γ_br r_i² ω_i "
                                    "(`fix viscous/sphere ... scale`)",
    "material.density": "in m_u/x_u³ (Table 12.1: 2000 = 2000 kg/m³)",
    "material.contact_lever": "at μ = 1 it moves φ_z, φ_J and C_J by less than their noise "
                              "([causes](../../../benchmarks/mercury/causes.md)), so the default "
                              "stays LAMMPS's",
    "particles.n": "N",
    "particles.mean_radius": "⟨r⟩, the length unit (radii rescaled so that the sample mean "
                             "is exact)",
    "particles.width": "w; r_min = 2⟨r⟩/(1+w)",
    "particles.seed": "generation is independent of the number of ranks",
    "integration.dt": "time step (Table 12.1: 0.0037, t_c of the smallest pair / 61.6); "
                      "refused when dt/t_c,eff ≥ 0.5, warned above 0.1 (the stability map in "
                      "BENCHMARKS.md)",
    "integration.skin": "any skin is correct; 0.1 gave +7 % over 0.3 at N = 4096",
    "integration.newton": "see [Contact engine](../contact-engine.md)",
    "integration.pair": "see [Contact engine](../contact-engine.md)",
    "output.sample_every": "samples at every multiple of it, and at each stage end",
    "output.contacts_every": "per-contact snapshots (with positions), at the first sample in "
                             "each interval of this many steps",
    "output.checkpoint_every": "steps between resume checkpoints",
    "output.dump_every": "the dump's columns: id radius x v ω, written `%.17g` (positions "
                         "round-trip exactly)",
    "output.rattler_min_contacts": "see [Estimators](../estimators.md)",
    "output.flush_every": "a killed run's file ends at the last write; a resume redoes from "
                          "its checkpoint anyway",
    "stages.generate.phi": "volume fraction of the gas",
    "stages.compress.until_phi": "stop at this φ",
    "stages.compress.until_p": "stop when p ≥ this (`fix halt`), capped at `max_phi`",
    "stages.decompress.until_phi": "stop at this φ",
    "stages.relax.max_steps": "the stage ends here if its criteria have not all held",
    "stages.relax.until_p": "p in LAMMPS via `fix halt`",
    "stages.relax.check_every": "steps between the `fix halt` checks",
    "stages.restart.checkpoint": "an earlier `checkpoint` stage of this scene",
    "stages.restart.path": "a restart file lmpflow wrote (its `X.json` sidecar beside it); "
                           "relative to the scene file",
}

#: Every stage's ``name``.
STAGE_NAME_NOTE = ("unique in the scene; addresses the stage (`stages.NAME.KEY`) and names its "
                   "checkpoint files")

#: What each stage type does, beyond its class's docstring.
STAGE_NOTES: dict[str, str] = {
    "generate": "The first stage only (or `restart`). A random non-overlapping gas at φ, "
                "Gaussian velocities with this rms speed, zero momentum.",
    "compress": "V = V0·exp(−ε̇ t) via `fix deform trate −ε̇/3 remap x`. With `max_inertial` "
                "the rate adapts between chunks: ε̇ = min(max_rate, max(strain_rate, "
                "I_max √(P/ρ)/d)) from the last sample's p (on a 2^(1/4) grid), so slow through "
                "jamming and fast above it; φ stays the exact integral of the rate (the "
                "`strain_rate` column).",
    "decompress": "V = V0·exp(+ε̇ t): unloading, for the chapter's φ_J (\"the pressure "
                  "becomes zero during unloading\"). With `slow_below_p` the adapted rate keeps "
                  "I_v ≤ `slow_max_inertial` below that pressure (a quasi-static unjamming, for "
                  "C_J) and ≤ `max_inertial` above it; `compress` takes the same pair.",
    "relax": "KE per particle and p are checked in LAMMPS (`fix halt`), `until_ek_ep` by "
             "lmpflow at each sample.",
    "checkpoint": "`write_restart checkpoints/NAME.restart` (with contact history) and "
                  "`NAME.json` metadata beside it.",
    "restart": "`clear`, `read_restart`, then the whole model is issued again (a restored "
               "pair style has no ghosts); starts a new *branch*.",
}

#: What each series column means (the code has the names and types, :mod:`lmpflow.io.schema`).
COLUMN_MEANINGS: dict[str, str] = {
    "step": "time step",
    "time": "simulation time, step·dt (LAMMPS's `time` sums it run by run: its last bits "
            "would depend on how a stage is chunked)",
    "strain_v": "ln(V0/V), V0 = volume of the generated gas",
    "phi": "volume fraction Σ(4/3)πr³ / V",
    "p": "P·d/k_n with P the contact (virial) pressure, `compute pressure NULL virial`, "
         "d = 2⟨r⟩",
    "ek_trans": "Σ½m v² over all spheres (LAMMPS `compute ke`, not per atom): non-affine, "
                "because `remap x` leaves v relative to the affine flow (tested)",
    "ek_rot": "Σ½Iω²",
    "ep_normal": "Σ½k_n δ², δ = r_i + r_j − |x_i − x_j|",
    "ep_tangential": "Σ½k_t|ξ|²: the plugin's stored springs; with pair granular "
                     "k_tξ = −(F_t + γ_t v_t,rel) reconstructed per contact (see `observe.py`)",
    "ek_ep": "ek_trans/(ep_normal + ep_tangential); inf when E_p = 0 < E_k, NaN when both "
             "are 0",
    "z": "2 N_c/N",
    "z_star": "mean contacts after iterated rattler removal (particles below "
              "`rattler_min_contacts` removed until none remain)",
    "n_contacts": "contacts N_c",
    "n_rattlers": "rattlers removed for `z_star`",
    "inertial_number": "I_v = ε̇_v d √(ρ/P), P in simulation units (NaN when P ≤ 0 or in "
                       "relax)",
    "max_overlap": "max δ / min(d_i, d_j) over contacts",
    "stage": "index into the root attribute `stage_names`",
    "branch": "0 for the main branch, +1 at each `restart` stage",
    "strain_rate": "volumetric rate at the sample (of the chunk that ended at it for an "
                   "adaptive stage; < 0 while decompressing)",
    "z_star_2": "z* under the iterated rattler rule with minimum 2 contacts",
    "z_star_4": "z* under the iterated rattler rule with minimum 4 contacts",
    "z_star_4_once": "z* after one removal pass with minimum 4 (C* = M4/N4)",
}

#: The per-snapshot datasets of ``/snapshots`` (:data:`lmpflow.io.store.SNAPSHOT_INFO`).
SNAPSHOT_MEANINGS: dict[str, str] = {
    "count": "its number of contacts",
    "natoms": "its number of positions: N, or 0",
    "step": "time step",
    "time": "simulation time",
    "phi": "volume fraction",
    "p": "pressure P·d/k_n",
    "stage": "index into `stage_names`",
    "branch": "branch index",
    "box": "edge lengths (a row of 3)",
}

#: The per-contact datasets of ``/snapshots/contacts`` (:data:`lmpflow.io.store.CONTACT_FIELDS`).
CONTACT_MEANINGS: dict[str, str] = {
    "id1": "atom id of one sphere",
    "id2": "atom id of the other",
    "delta_n": "normal overlap δ = r_i + r_j − |x_i − x_j|",
    "fn": "normal force magnitude (elastic + damping)",
    "ft": "|F_t| (spring + dashpot)",
    "sliding": "|F_t| at μ|F_n| (relative tolerance 1e-9)",
}

#: Root attributes of ``observables.h5`` (written by :meth:`lmpflow.io.store.RunStore.create`
#: and the driver).
ROOT_ATTRIBUTES: dict[str, str] = {
    "config": "the validated scene, JSON",
    "deck": "the rendered LAMMPS deck",
    "lmpflow_version": "lmpflow's version",
    "lammps_version": "LAMMPS's version",
    "lammps_packages": "LAMMPS's installed packages, JSON",
    "mpi_ranks": "ranks the run used",
    "seed": "`particles.seed`",
    "stage_names": "the stages' names in order, JSON (the `stage` column indexes it)",
    "created": "when the file was created",
    "error": "the error, if the run failed",
}


# --------------------------------------------------------------------------------------------
# Scene and sweep keys


def _type(annotation: Any) -> str:
    """A field's type for a reader: ``float``, ``int or none``, ``"a" | "b"``."""
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return " \\| ".join(f'`"{a}"`' for a in typing.get_args(annotation))
    if origin is typing.Annotated:
        return _type(typing.get_args(annotation)[0])
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        names = [_type(a) for a in args if a is not type(None)]
        return " or ".join(names) + (" (optional)" if type(None) in args else "")
    if origin in (list, dict):
        return f"{origin.__name__} of " + ", ".join(_type(a) for a in args)
    if annotation is Any:
        return "any"
    return getattr(annotation, "__name__", str(annotation))


def _number(v: Any) -> str:
    """``1e5``, ``0.0037``, ``1e-100``, ``5e7``: the shortest exact form a reader types."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return repr(v)
    if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
        mant, exp = f"{float(v):.12e}".split("e")
        return f"{mant.rstrip('0').rstrip('.')}e{int(exp)}"
    return f"{v:.12g}"


def _range(field: FieldInfo) -> str:
    """The allowed range from the field's constraints (``> 0, ≤ 1``, a pattern)."""
    parts = []
    for m in field.metadata:
        for attr, sign in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤")):
            v = getattr(m, attr, None)
            if v is not None:
                parts.append(f"{sign} {_number(v)}")
        if getattr(m, "pattern", None):
            parts.append(f"pattern `{m.pattern}`")
        if getattr(m, "min_length", None):
            parts.append(f"length ≥ {m.min_length}")
    return ", ".join(parts) or "–"


def _default(field: FieldInfo) -> str:
    if field.is_required():
        return "required"
    if field.default_factory is not None:
        value = field.default_factory()  # type: ignore[call-arg]
    else:
        value = field.default
    if value is PydanticUndefined:
        return "required"
    if isinstance(value, BaseModel):
        return "(table)"
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return f"`{_number(value)}`" if isinstance(value, (int, float)) else f"`{value!r}`"


ROLE = re.compile(r":(?:func|mod|data|class|meth|attr):`~?([^`]+)`")
"""A Sphinx cross-reference in a docstring (``:func:`x```), shown as code (``x``)."""


def _cell(text: str) -> str:
    """One table cell: one line, its bars escaped, no ``<`` read as HTML (``<r>``), and a
    docstring's Sphinx roles as code."""
    text = ROLE.sub(r"`\1`", text)
    return " ".join(text.split()).replace("|", "\\|").replace("<", "&lt;")


def _doc(model: type[BaseModel]) -> str:
    return _cell((model.__doc__ or "").replace("\\|", "|")).replace("\\|", "|")


def scene_fields() -> list[tuple[str, FieldInfo]]:
    """Every key of a scene file, dotted, in the models' order (stage keys as
    ``stages.TYPE.KEY``)."""
    from lmpflow.model import config

    out: list[tuple[str, FieldInfo]] = []
    for name, field in config.Scene.model_fields.items():
        model = field.annotation
        if name == "stages":
            for stage in stage_models():
                kind = typing.get_args(stage.model_fields["type"].annotation)[0]
                out += [(f"stages.{kind}.{k}", f) for k, f in stage.model_fields.items()
                        if k != "type"]
        elif isinstance(model, type) and issubclass(model, BaseModel):
            out += [(f"{name}.{k}", f) for k, f in model.model_fields.items()]
        else:
            out.append((name, field))
    return out


def stage_models() -> list[type[BaseModel]]:
    """The stage models of the ``[[stages]]`` union, in its order."""
    from lmpflow.model import config

    union = typing.get_args(typing.get_args(config.Stage)[0])
    return [m for m in union if isinstance(m, type) and issubclass(m, BaseModel)]


def sweep_fields() -> list[tuple[str, FieldInfo]]:
    """Every key of a sweep file (``execution.KEY`` for the execution table)."""
    from lmpflow.studies.spec import Execution, SweepSpec

    out = [(k, f) for k, f in SweepSpec.model_fields.items() if k not in ("execution", "folder")]
    out += [(f"execution.{k}", f) for k, f in Execution.model_fields.items()]
    return out


SWEEP_NOTES: dict[str, str] = {
    "name": "the sweep folder's default name (`runs/NAME`)",
    "description": "free text, kept in `sweep.json`",
    "base": "a shipped config name or a path, relative to the sweep file",
    "mode": "`product`: every combination of the axes; `zip`: the i-th value of every axis "
            "together",
    "axes": "key -> list of values, keys as in `--set` (`material.mu`, "
            "`stages.window.strain_rate`)",
    "reuse_prepared": "keys changed after the p_z checkpoint only (`material.gamma_n`): "
                      "branches start from the packing prepared with the base value; "
                      "stage keys always branch",
    "execution.scheduler": "`local`: a pool on this machine, each job its own process; "
                           "`dask`: a Dask cluster",
    "execution.watchdog": "default 3600",
}


def _table(rows: list[tuple[str, FieldInfo]], notes: dict[str, str], prefix: str = "") -> str:
    lines = ["| key | type | default | allowed | meaning |", "|---|---|---|---|---|"]
    if prefix == "stage":  # the name first, then the keys in the model's order
        rows = sorted(rows, key=lambda r: not r[0].endswith(".name"))
    for key, field in rows:
        shown = key.split(".", 2)[-1] if prefix == "stage" else key.removeprefix(prefix)
        note = notes.get(key) or (STAGE_NAME_NOTE if prefix == "stage" and shown == "name"
                                  else None)
        text = _cell("; ".join(p for p in (field.description, note) if p))
        lines.append(f"| `{shown}` | {_type(field.annotation)} | {_default(field)} | "
                     f"{_cell(_range(field))} | {text} |")
    return "\n".join(lines)


HEADER = ("<!-- Generated by docs/gen_reference.py from the code; do not edit (make docs "
          "rewrites it, and the docs build fails when it is stale). -->\n")


def config_reference() -> str:
    """The Markdown of the scene and sweep file reference."""
    from lmpflow.model import config

    fields = scene_fields()
    out = [HEADER, "# Config reference", "",
           "Every key a scene file (`inputs/configs/*.toml`, or one's own) and a sweep file "
           "(`inputs/sweeps/*.toml`) takes, read from lmpflow's own models "
           "(`lmpflow/model/config.py`, `lmpflow/model/stages.py`, `lmpflow/studies/spec.py`): "
           "type, default, allowed "
           "range and meaning. Defaults are the chapter's Table 12.1, in its dimensionless "
           "units (length ⟨r⟩, time t_u, mass density 2000; pressure p = P d/k_n). A value "
           "outside its range, an unknown key or a wrong type is refused before any work, "
           "with the key, the value and the allowed range.", "",
           "A scene file may instead name a `base` (a shipped name or a path relative to the "
           "file) and hold only what differs: see the [tutorial](../tutorial.md#2-a-scene-of-"
           "your-own). In such a file a `[[stages]]` entry names a stage of the base: "
           "without `type` its keys update that stage, with `type` it replaces it whole, "
           "`remove = true` removes it; an entry with a new name is added at the end, or "
           "`after = \"NAME\"` / `before = \"NAME\"` a stage of the base "
           "(`lmpflow/model/inherit.py`).", "",
           "| key (in an inheriting scene's `[[stages]]`) | type | meaning |",
           "|---|---|---|",
           "| `remove` | bool | `true`: the base's stage of this name is removed |",
           "| `after` | str | a new stage goes right after the base's stage of this name |",
           "| `before` | str | a new stage goes right before the base's stage of this name |",
           "",
           "## Scene", ""]
    top = [(k, f) for k, f in fields if "." not in k]
    out += [_table(top, NOTES), ""]
    for group, field in config.Scene.model_fields.items():
        model = field.annotation
        if group == "stages" or not (isinstance(model, type) and issubclass(model, BaseModel)):
            continue
        out += [f"## `[{group}]`", "", _doc(model) + f" In `--set`, sweeps and presets: "
                f"`{group}.KEY`.", "",
                _table([(k, f) for k, f in fields if k.startswith(f"{group}.")], NOTES,
                       prefix=f"{group}."), ""]
    out += ["## `[[stages]]`", "",
            "A list of stages, run in order, each with a `type` and a unique `name` (letters, "
            "digits and `_`, starting with a letter; `last` and `resume` are reserved), "
            "addressed as `stages.NAME.KEY` in `--set`, sweeps and presets. The first is "
            "`generate` or `restart`.", ""]
    for stage in stage_models():
        kind = typing.get_args(stage.model_fields["type"].annotation)[0]
        rows = [(k, f) for k, f in fields if k.startswith(f"stages.{kind}.")]
        out += [f"### `{kind}`", "", _doc(stage), "", STAGE_NOTES.get(kind, ""), "",
                _table(rows, NOTES, prefix="stage"), ""]
    out += ["## Sweep files", "",
            "A sweep file declares a study: a base scene, the axes it varies and how its "
            "jobs run ([Studies](../studies.md)); `execution` is a table of its own.", "",
            _table(sweep_fields(), SWEEP_NOTES), ""]
    return "\n".join(out).rstrip() + "\n"


def schema_reference() -> str:
    """The Markdown of the HDF5 layout of ``observables.h5``."""
    from lmpflow.io import schema, store

    out = [HEADER, "# HDF5 schema (`observables.h5`)", "",
           "One file per run, written by `lmpflow/io/h5writer.py` and read by "
           "`lmpflow/io/store.py`; the columns and their types "
           "are those of `lmpflow/io/schema.py`. Units are the chapter's (lengths in ⟨r⟩, "
           "time in t_u, energies in m_u x_u²/t_u², pressure p = P d/k_n with d = 2⟨r⟩).", "",
           "## `/series/<column>`", "",
           "1-D datasets, one row per sample, in this order:", "",
           "| column | type | meaning |", "|---|---|---|"]
    for col in schema.COLUMNS:
        since = "" if col in schema.FIRST_COLUMNS else " (a file of an earlier version may " \
                                                       "lack it: read as NaN)"
        out.append(f"| `{col}` | `{schema.column_dtype(col)}` | "
                   f"{_cell(COLUMN_MEANINGS.get(col, ''))}{since} |")
    out += ["", "## `/snapshots`", "",
            "Per-contact snapshots as contiguous ragged arrays: one row per snapshot in", "",
            "| dataset | type | meaning |", "|---|---|---|"]
    for name, dtype in store.SNAPSHOT_INFO.items():
        out.append(f"| `snapshots/{name}` | `{dtype}` | {_cell(SNAPSHOT_MEANINGS.get(name, ''))} |")
    out += ["", "and all snapshots' contacts one after the other, snapshot k's at rows "
            "`o_k … o_k + count[k] − 1` with `o_k = count[0] + … + count[k−1]`:", "",
            "| dataset | type | meaning |", "|---|---|---|"]
    for name, dtype in store.CONTACT_FIELDS.items():
        out.append(f"| `snapshots/contacts/{name}` | `{dtype}` | "
                   f"{_cell(CONTACT_MEANINGS.get(name, ''))} |")
    out += ["| `snapshots/atoms/x` | `f8` (rows of 3) | positions ordered by id, `natoms` rows "
            "per snapshot, likewise |", "",
            "A flush appends to each dataset once, so that snapshots cost no HDF5 objects. "
            "Files of the earlier layout, a `/contacts/NNNNNN` group per snapshot, are read "
            "as before and rewritten in this layout when a run of theirs is resumed. "
            "`lmpflow.io.store.read_snapshot(run, k)` returns snapshot k as a dict of arrays; "
            "with h5py alone:", "",
            "```python",
            "o = np.r_[0, np.cumsum(f[\"snapshots/count\"])]",
            "fn = f[\"snapshots/contacts/fn\"][o[k]:o[k + 1]]",
            "```", "",
            "## Other groups", "",
            "- `/particles/radius`: the radii ordered by id (written with the first snapshot).",
            "- `/checkpoints`: one attribute per named checkpoint (JSON metadata).", "",
            "## Root attributes (provenance)", "",
            "| attribute | meaning |", "|---|---|"]
    out += [f"| `{k}` | {_cell(v)} |" for k, v in ROOT_ATTRIBUTES.items()]
    out += ["", "Read a run's series as a pandas DataFrame with "
            "`lmpflow.io.store.read_series(run_dir)`, its snapshots with "
            "`lmpflow.io.store.iter_snapshots(run_dir)`. A reader of one's own should open the "
            "file with `h5py.File(path, \"r\", locking=False)` and reopen it to see new rows "
            "([Reliability](../reliability.md)).", ""]
    return "\n".join(out)


def folder_reference() -> str:
    """The Markdown of the run folder's files: :mod:`lmpflow.io.folder`'s own list."""
    from lmpflow.io import folder

    doc = (folder.__doc__ or "").strip().split("\n")
    start = next(i for i, line in enumerate(doc) if line.rstrip().endswith("::"))
    end = next(i for i in range(start + 2, len(doc)) if doc[i] and not doc[i].startswith(" "))
    listing = [line[4:] for line in doc[start + 1:end]]
    after = " ".join(" ".join(doc[end:]).split()).replace("``", "`")
    return "\n".join([HEADER, "# The run folder", "",
                      "Every file a run writes, as `lmpflow/io/folder.py` (the only module that "
                      "names them) lists them. `lmpflow run CONFIG` writes `runs/NAME/` "
                      "(`--out DIR` elsewhere); a study's runs live in its store and are "
                      "linked from `SWEEP_DIR/runs/`.", "", "```text",
                      *[line.rstrip() for line in listing if line.strip()], "```", "",
                      after.replace(":func:", ""), ""])


def modules_reference() -> str:
    """Every module of ``lmpflow/`` with the first sentence of its docstring (read with
    :mod:`ast`, nothing imported). Not committed: the docs build writes it on the site only
    (``docs/hooks.py``), so that it follows every module as it is."""
    import ast

    pkg = ROOT / "lmpflow"
    out = ["# Modules", "",
           "Every module of `lmpflow/` and what its docstring says it is, written by the docs "
           "build from the source (see [the flow](../flow.md) for how they fit together).", ""]
    for folder in [pkg, *sorted(p.parent for p in pkg.rglob("*/__init__.py"))]:
        rows = []
        for path in sorted(folder.glob("*.py")):
            doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
            first = " ".join(doc.split("\n\n")[0].split())
            rows.append(f"| `{path.relative_to(ROOT).as_posix()}` | {_cell(first)} |")
        out += [f"## `{folder.relative_to(ROOT).as_posix()}/`", "", "| module | what it is |",
                "|---|---|", *rows, ""]
    return "\n".join(out)


PAGES = {"config.md": config_reference, "hdf5.md": schema_reference,
         "run-folder.md": folder_reference}


def write(out: Path = OUT) -> list[Path]:
    """Write the pages; return those whose content changed (were stale or new)."""
    out.mkdir(parents=True, exist_ok=True)
    changed = []
    for name, make in PAGES.items():
        path, text = out / name, make()
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
            changed.append(path)
    return changed


def stale(out: Path = OUT) -> list[Path]:
    """The pages whose committed text differs from what the code gives now."""
    return [out / n for n, make in PAGES.items()
            if not (out / n).exists() or (out / n).read_text() != make()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a page is stale")
    args = ap.parse_args(argv)
    if args.check:
        bad = stale()
        for p in bad:
            print(f"stale: {p.relative_to(ROOT)} (run python docs/gen_reference.py)")
        return 1 if bad else 0
    for p in write():
        print(f"wrote {p.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
