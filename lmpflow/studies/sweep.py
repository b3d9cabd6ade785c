"""Parameter studies: expand a sweep file into runs that share content-addressed stages.

A sweep file (TOML)::

    name = "friction"
    base = "default"                 # a shipped config name, or a path (relative to the file)
    set = ["particles.n=500"]        # overrides of the base, for every run
    mode = "product"                 # or "zip": axes as parallel lists
    reuse_prepared = []              # material/particle keys that may change after the
                                     # prepared packing (the p_z checkpoint) without
                                     # re-preparing it
    [axes]
    "material.mu" = [0.0001, 0.1, 1.0]
    [execution]
    workers = 2                      # local pool: default cores // ranks
    ranks = 1                        # MPI ranks per run (mpiexec -n ranks)
    scheduler = "local"              # or "dask": address = "tcp://..." or [execution.jobqueue]
    watchdog = 3600                  # s a run may go without progress (lmpflow run --watchdog)

Each run's scene is cut at its last ``restart`` stage. The *prepare* stage group (everything
before it: gas, compression to p_z, checkpoint, further loading) has identity
``sha256(version, material, particles, integration, output, stages)``; the *branch* (the
restart and what follows) has ``sha256(prepare id, its material/integration/output, its
stages)``. Both live in ``STORE/<id>`` (default ``STORE`` = ``store/`` beside ``DIR``, shared
by the studies run there; ``DIR/runs/<id>`` are links to the study's branches): an identity
whose folder
holds a finished run is not recomputed; an unfinished one is resumed from its last
checkpoint. A change of a key listed in ``reuse_prepared`` is applied to the branch only, so
the branch starts from the packing prepared with the base value (the chapter does this for
gamma_n and gamma_t, and re-prepares for mu and k_t); a stage key such as
``stages.window.strain_rate`` only ever changes the branch.

Every run is a separate process (``lmpflow run``), so a LAMMPS crash or a kill fails that run
only: it is recorded with its reason in ``DIR/sweep.json`` and the others go on.

This module plans a sweep (:func:`expand`: the jobs and their identities; :func:`tree`, the
``--dry-run``) and is the studies' one import: it re-exports the jobs and their record
(:mod:`lmpflow.studies.jobs`) and their execution (:mod:`lmpflow.studies.execute`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
from pathlib import Path
from typing import Any

from lmpflow.errors import ConfigError
from lmpflow.io import runstate
from lmpflow.io.folder import checkpoint
from lmpflow.io.tables import seed_note
from lmpflow.model.config import apply_overrides, from_dict, read_raw, typed
from lmpflow.model.estimate import stage_steps
from lmpflow.simulate.inputs import check_restarts
from lmpflow.studies import spec as spec_model
from lmpflow.studies.execute import (
    ADDRESS_TIMEOUT,
    MAX_WAITS,
    Pool,
    busy_counts,
    check_scheduler,
    command,
    execute_command,
    execute_job,
    executor,
    lay_out,
    link_branch,
    run_sweep,
)
from lmpflow.studies.jobs import (
    ATOM_STEPS_PER_SECOND,
    Job,
    Sweep,
    format_duration,
    leaf_folders,
    refresh_status,
    run_status,
    save,
    unfinished_leaves,
)
from lmpflow.studies.spec import SweepSpec
from lmpflow.version import IDENTITY_VERSION

__all__ = [
    "ADDRESS_TIMEOUT", "ATOM_STEPS_PER_SECOND", "IDENTITY_VERSION", "MAX_WAITS", "NAME_MAX",
    "PATH_MAX", "Job", "Pool", "Sweep", "busy_counts", "check_path", "check_scheduler", "command",
    "estimate_steps", "execute_command", "execute_job", "executor", "expand", "lay_out",
    "leaf_folders", "leaf_seeds", "link_branch", "load_spec", "refresh_status", "run_status",
    "run_sweep", "save", "tree", "unfinished_leaves",
]


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def _key_in(key: str, keys: list[str]) -> bool:
    return any(key == k or key.startswith(k + ".") for k in keys)


def _combinations(axes: dict[str, list[Any]], mode: str) -> list[dict[str, Any]]:
    keys = list(axes)
    if not keys:
        return [{}]
    if mode == "zip":
        lengths = {k: len(v) for k, v in axes.items()}
        if len(set(lengths.values())) != 1:
            raise ConfigError(f"sweep mode = 'zip': axes have different lengths {lengths}")
        return [dict(zip(keys, vals)) for vals in zip(*axes.values())]
    if mode != "product":
        raise ConfigError(f"sweep mode = {mode!r}: allowed 'product', 'zip'")
    return [dict(zip(keys, vals)) for vals in itertools.product(*axes.values())]


def estimate_steps(scene: dict[str, Any], phi0: float | None = None) -> float:
    """Rough step count of a scene (for --dry-run and the ETA): the cost model's,
    :func:`lmpflow.model.estimate.stage_steps`."""
    return stage_steps(scene, phi0)[0]


def load_spec(path: str | Path) -> SweepSpec:
    """Read a sweep TOML (a path, or a shipped name from ``inputs/sweeps``), validated."""
    return spec_model.load(path)


def expand(spec: SweepSpec | dict[str, Any], out: str | Path,
           store: str | Path | None = None) -> Sweep:
    """All jobs of a sweep, validated before any work starts (ConfigError on bad input).

    Prepares and branches live in ``store`` (default: ``store/`` beside ``out``), so that
    studies run into sibling folders share them; ``out/runs`` links to the branches.
    """
    spec = spec_model.parse(spec)
    check_path("--out", out)
    out = Path(out).resolve()
    store = Path(store).resolve() if store else out.parent / "store"
    check_path("--store", store)
    base_ref = spec.base
    beside = Path(spec.folder) / base_ref  # a path relative to the sweep file
    base = read_raw(beside if beside.exists() else base_ref)
    common = typed(spec.set)
    axes = {k: (v if isinstance(v, list) else [v]) for k, v in spec.axes.items()}
    reuse = list(spec.reuse_prepared)
    execution = spec.execution.resolved(os.cpu_count() or 1)
    jobs: dict[str, Job] = {}
    leaves: list[str] = []
    for combo in _combinations(axes, spec.mode):
        overrides = common + list(combo.items())
        prep_overrides = common + [(k, v) for k, v in combo.items() if not _key_in(k, reuse)]
        leaf_raw = apply_overrides(base, overrides)
        prep_raw = apply_overrides(base, prep_overrides)
        # the whole scene must be valid, also against the restart files it reads, before
        # any work
        check_restarts(from_dict(leaf_raw))
        from_dict(prep_raw)
        stages = leaf_raw["stages"]
        cut = max((i for i, s in enumerate(stages) if s["type"] == "restart"), default=None)
        if cut is None:
            raise ConfigError(f"sweep base {base_ref!r}: needs a restart stage (the branch "
                              "point); found stages "
                              f"{[s.get('name', s['type']) for s in stages]}")
        restart = stages[cut]
        prep_scene = {k: v for k, v in prep_raw.items() if k != "stages"}
        prep_scene["stages"] = prep_raw["stages"][:cut]
        prep_scene["name"] = f"{spec.name}-prepare"
        pid: str | None = None  # a base that starts from a restart file prepares nothing
        if cut > 0:
            pid = _digest({"v": IDENTITY_VERSION,
                           **{k: v for k, v in prep_scene.items() if k != "name"}})
        if pid is not None and pid not in jobs:
            prep_names = {st.get("name") for st in prep_scene["stages"]}
            jobs[pid] = Job(pid, "prepare", store / pid, prep_scene,
                            {k: v for k, v in combo.items() if not _key_in(k, reuse) and (
                                not k.startswith("stages.") or k.split(".")[1] in prep_names)})
            jobs[pid].est_steps = estimate_steps(prep_scene)
        branch_stages = [{"type": "restart", "name": restart["name"],
                          "path": str(store / str(pid) / checkpoint(restart["checkpoint"]))
                          if restart.get("checkpoint") else restart["path"]}]
        branch_stages += stages[cut + 1:]
        leaf_scene = {k: v for k, v in leaf_raw.items() if k != "stages"}
        leaf_scene["stages"] = branch_stages
        source = {} if pid is not None else {"v": IDENTITY_VERSION,
                                             "source": _restart_identity(restart["path"])}
        bid = _digest({"parent": pid, **{k: v for k, v in leaf_scene.items()
                                         if k not in ("name", "stages")},
                       "stages": stages[cut + 1:], "checkpoint": restart.get("checkpoint"),
                       **source})
        leaf_scene["name"] = f"{spec.name}-{bid[:8]}"
        if bid not in jobs:
            phi_start = (stage_steps(prep_scene)[1].get(restart.get("checkpoint"))
                         if pid is not None else _restart_phi(restart["path"]))
            jobs[bid] = Job(bid, "branch", store / bid, leaf_scene, combo, parent=pid,
                            est_steps=estimate_steps(leaf_scene, phi_start))
            if pid is not None:
                jobs[pid].children.append(bid)
            leaves.append(bid)
    check_scheduler(execution)
    sw = Sweep(spec.name, out, jobs, execution, leaves, store)
    refresh_status(sw)
    return sw


def _restart_identity(path: str) -> dict[str, Any]:
    """What names the restart file a base scene starts from in its branches' identity: its
    absolute path and content (the sha256 of its lmpflow sidecar, else of the file), so a
    file rewritten in place is a new starting point."""
    try:
        sha = runstate.restart_metadata(path).get("sha256")
    except (OSError, ConfigError):
        sha = None
    if not isinstance(sha, str):
        try:
            sha = runstate.sha256(path)
        except OSError as err:
            raise ConfigError(f"sweep base: restart path = {path!r}: cannot be read "
                              f"({err.strerror or err}); allowed: an existing restart "
                              "file") from None
    return {"path": str(Path(path).resolve()), "sha256": sha}


def _restart_phi(path: str) -> float | None:
    """phi of a restart file from its lmpflow sidecar, None if unknown."""
    try:
        return float(runstate.restart_metadata(path)["phi"])
    except (OSError, ConfigError, KeyError, TypeError, ValueError):
        return None


NAME_MAX = 255
"""Bytes of one path component on Linux file systems (ext4, xfs, btrfs, tmpfs, NFS)."""
PATH_MAX = 4096


def check_path(option: str, path: str | Path) -> None:
    """ConfigError naming ``option`` when ``path`` cannot be a folder here: a component
    longer than :data:`NAME_MAX` bytes (the store's entries add ``/<16 hex>/checkpoints/...``
    below it), the whole longer than :data:`PATH_MAX`, or a NUL byte."""
    text = str(path)
    if "\0" in text:
        raise ConfigError(f"{option} {text!r}: holds a NUL byte; allowed: a path without it")
    for part in Path(text).parts:
        size = len(os.fsencode(part))
        if size > NAME_MAX:
            raise ConfigError(f"{option} {text[:60]}...: a path component of {size} bytes "
                              f"({part[:20]}...); allowed: at most {NAME_MAX} bytes each")
    if len(os.fsencode(text)) > PATH_MAX - 200:  # room for the store's own names below it
        raise ConfigError(f"{option}: a path of {len(os.fsencode(text))} bytes; allowed: at "
                          f"most {PATH_MAX - 200}")


def tree(sw: Sweep) -> str:
    """The stage tree with cache state and estimated cost (``--dry-run``)."""
    lines = [f"sweep {sw.name!r} -> {sw.out}"]
    todo = 0.0
    for p in sw.roots:
        if p.kind == "branch":  # its base starts from a restart file
            lines.append(f"branch {p.id}  {_params(p.params)}  [{p.status}]  "
                         f"~{p.est_steps:.3g} steps, ~{format_duration(p.est_seconds)}  (from "
                         f"{p.scene['stages'][0]['path']})")
        else:
            lines.append(f"prepare {p.id}  {_params(p.params)}  [{p.status}]  "
                         f"~{p.est_steps:.3g} steps, ~{format_duration(p.est_seconds)}")
        todo += p.est_seconds if p.status != "cached" else 0.0
        for cid in p.children:
            c = sw.jobs[cid]
            lines.append(f"  └─ branch {c.id}  {_params(c.params)}  [{c.status}]  "
                         f"~{c.est_steps:.3g} steps, ~{format_duration(c.est_seconds)}")
            todo += c.est_seconds if c.status != "cached" else 0.0
    n = {s: sum(j.status == s for j in sw.jobs.values()) for s in ("cached", "resume", "pending")}
    workers = int(sw.execution["workers"])
    lines.append(f"{len(sw.jobs)} jobs: {n['cached']} cached, {n['resume']} to resume, "
                 f"{n['pending']} to run; estimated {format_duration(todo)} of CPU, "
                 f"~{format_duration(todo / workers)} on {workers} worker{'s' * (workers != 1)}")
    lines.append(f"seeds: {seed_note(leaf_seeds(sw))}")
    if sw.store is not None:
        lines.append(f"store {sw.store}" + ("" if sw.store.exists() else
                                              " (a new folder: created when the sweep runs)"))
    return "\n".join(lines)


def leaf_seeds(sw: Sweep) -> list[tuple[str, int]]:
    """(parameter point, seed) of each branch: its parameters but the seed, and its scene's
    ``particles.seed``."""
    out = []
    for jid in sw.leaves:
        j = sw.jobs[jid]
        point = json.dumps({k: v for k, v in j.params.items() if k != "particles.seed"},
                           sort_keys=True, default=str)
        out.append((point, int(j.scene.get("particles", {}).get("seed", 1))))
    return out


def _params(p: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in p.items()) or "(base)"
