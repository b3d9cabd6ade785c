"""Summarise a run: jamming point, state at p_z, by the chapter's definitions.

Every estimator of :mod:`lmpflow.post.jamming` is reported under ``estimators`` with its value,
uncertainty, method and flag:

* ``phi_J_energy``: the chapter's energy criterion (first phi on loading where E_k/E_p <
  ``threshold``, 1e-5), flagged *rate-contaminated* where the measured elastic baseline of
  E_k/E_p is within 10x of the threshold;
* ``phi_J_p0``: p -> 0 extrapolation of the loading branch;
* ``phi_J_unload``, ``phi_J_unload_cross``: on an unloading branch (``decompress`` stages),
  the p -> 0 extrapolation and the phi where p falls below 1e-6 (the chapter: "the volume
  fraction at which the pressure becomes zero during unloading");
* ``C_J_p0`` (and ``C_J_p0_rule2``, ``C_J_p0_rule4``, ``C_J_p0_rule4_once``): z* extrapolated
  to p -> 0 on loading, under the scene's rattler rule and the others; ``C_J_p0_unload`` the
  same on the unloading branch; ``C_J_p0_unload_low`` (and its rules) the same from the
  pressure windows next to p = 0, failed where the unloading is dynamic there (a quasi-static
  unloading's C_J); ``C_J_at_phi``: z* of the loading branch at the loading branch's own
  phi_J (``phi_J_p0``, else ``phi_J_energy``); ``C_J_at_phi_energy``: z* at the energy
  criterion's phi_J (the chapter's phi_J; never chosen as ``C_J``: z* rises steeply past
  jamming, so at a finite rate it lies well above z* -> p = 0, +0.55 at mu = 1 loaded at 1e-5,
  benchmarks/mercury/rattler.md).

``phi_J`` (``phi_J_err``, ``phi_J_estimator``) is the first usable of ``phi_J_unload``,
``phi_J_p0``, ``phi_J_energy``; ``C_J`` is the first usable of ``C_J_p0_unload_low``,
``C_J_p0_unload`` (when phi_J comes from unloading), ``C_J_p0``, ``C_J_at_phi``, all under
the scene's rattler rule.
``phi_J_flag`` / ``C_J_flag`` say why a value is not to be trusted: a failed or flagged
estimator, a phi_J at or past phi_z, a C_J outside the isostatic bounds.
An unloading estimator whose own fit windows are dynamic (median E_k/E_p there above
:data:`lmpflow.post.jamming.DYNAMIC_EK_EP`, :func:`dynamic_unloading`) is flagged, and so not
chosen. An unloading that is dynamic next to p = 0 only (1e-6 <= p <= 3e-4, where
``C_J_p0_unload_low`` then fails) still gives ``phi_J_unload`` and ``C_J_p0_unload`` from
their windows above it, and ``phi_J_note`` / ``C_J_note`` say so.
``lambda``, ``gamma_p`` (with ``_err``): fit of eq. (12.7) on the loading branch above phi_J
(:func:`lmpflow.post.jamming.fit_pressure_law`). ``phi_z``, ``ek_ep_z``: where p first reaches
``p_z`` on the loading branch (interpolated; ``phi_z_err`` half the sample spacing,
``ek_ep_z_err`` the 16-84 % half-range of E_k/E_p over 0.9 p_z <= p <= p_z).

A run's ``_err`` is its own fit's; a chaotic packing's realisation noise (two seeds of one
protocol) is often several times larger. :func:`summarize_run` adds it to ``phi_J``, ``C_J`` and
``phi_z`` where it was measured for the estimator, mu and N (``<key>_noise``,
``<key>_noise_note``, ``<key>_err_total``: :func:`add_noise`), and says so where it was not.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from lmpflow.io.folder import RunFolder, is_run, write_json
from lmpflow.io.output import cached_json, code_version, fingerprint, stamps
from lmpflow.io.store import RunData, read_run, read_scene
from lmpflow.io.store import scene_of as scene_of  # re-exported: the store validates it
from lmpflow.model.config import Scene, rattler_rule
from lmpflow.post.noise import NOISE_KEYS as NOISE_KEYS  # re-exported: a summary's error bars
from lmpflow.post.noise import NOISE_TABLE as NOISE_TABLE
from lmpflow.post.noise import add_noise as add_noise
from lmpflow.post.noise import noise_table as noise_table
from lmpflow.post.noise import realisation_noise as realisation_noise
from lmpflow.post.params import run_params

if TYPE_CHECKING:  # imported where it fits: a cached summary needs no scipy.optimize
    from lmpflow.post import jamming

RULE_COLUMNS = {"rule2": "z_star_2",  # iterated removal of particles with < 2 contacts
                "rule4": "z_star_4",  # the same with < 4
                "rule4_once": "z_star_4_once"}  # one removal pass, < 4 contacts (M4/N4)


def loading_branch(df: pd.DataFrame, stage_types: list[str]) -> pd.DataFrame:
    """Rows of branch 0 sampled during compression stages."""
    compress = [i for i, t in enumerate(stage_types) if t == "compress"]
    return df[(df["branch"] == 0) & df["stage"].isin(compress)].reset_index(drop=True)


def unloading_branch(df: pd.DataFrame, stage_types: list[str]) -> pd.DataFrame:
    """Rows sampled during decompression stages (any branch)."""
    idx = [i for i, t in enumerate(stage_types) if t == "decompress"]
    return df[df["stage"].isin(idx)].reset_index(drop=True)


def pz_crossing(p: np.ndarray, p_z: float) -> int | None:
    """The sample where the loading reaches p_z to stay: the first k with p[k] >= p_z and
    p >= p_z/2 at every later sample. A dynamic pressure that passes p_z before jamming (a
    fast gas compression, then its relaxation to p ~ 0) is not the packing's p_z; an event's
    pressure drop (a few per cent) does not undo the crossing."""
    above = p >= p_z
    # stays[k]: no sample from k on falls below p_z / 2
    stays = np.minimum.accumulate((p >= 0.5 * p_z)[::-1])[::-1]
    hit = np.flatnonzero(above & stays)
    return int(hit[0]) if len(hit) else None


def _choose(ests: dict[str, jamming.Estimate], order: tuple[str, ...]) -> jamming.Estimate | None:
    """The first estimator in ``order`` with a value and no flag, else the first with a value."""
    have = [e for e in (ests[k] for k in order if k in ests)
            if e.value is not None and np.isfinite(e.value)]
    return next((e for e in have if not e.flag), have[0] if have else None)


def _reported(key: str, est: jamming.Estimate | None, extra: str) -> dict[str, Any]:
    """``key``, ``key_err``, ``key_estimator``, ``key_flag`` of the chosen estimate."""
    flags = [f"no estimator of {key} succeeded"] if est is None else [
        f for f in (f"{est.name}: {est.flag}" if est.flag else "", extra) if f]
    return {key: None if est is None else est.value, f"{key}_err": None if est is None else
            est.err, f"{key}_estimator": None if est is None else est.name,
            f"{key}_flag": "; ".join(flags)}


def estimators(load: pd.DataFrame, unload: pd.DataFrame | None, *,
               threshold: float) -> dict[str, jamming.Estimate]:
    """Every jamming estimator of a loading (and optional unloading) branch."""
    from lmpflow.post import jamming

    phi, p = load["phi"].to_numpy(), load["p"].to_numpy()
    out = {"phi_J_energy": jamming.energy_criterion(phi, p, load["ek_ep"].to_numpy(), threshold),
           "phi_J_p0": jamming.phi_j_from_pressure(phi, p)}
    if unload is not None and len(unload):
        uphi, up = unload["phi"].to_numpy(), unload["p"].to_numpy()
        out["phi_J_unload"] = jamming.phi_j_from_pressure(uphi, up, name="phi_J_unload")
        out["phi_J_unload_cross"] = jamming.unloading_crossing(uphi, up)
        out.update(_coordination(unload, "C_J_p0_unload"))
        out.update(_coordination(unload, "C_J_p0_unload_low", quasistatic=True))
        for key, windows in (("C_J_p0_unload", jamming.C_WINDOWS),
                             ("phi_J_unload", jamming.P_WINDOWS)):
            dyn = dynamic_unloading(unload, windows=windows)  # its own fit windows flow
            if dyn and out[key].value is not None:
                out[key] = replace(out[key], flag="; ".join(
                    f for f in (out[key].flag, f"dynamic unloading in its fit windows "
                                f"({dyn})") if f))
    out.update(_coordination(load, "C_J_p0"))
    return out


def dynamic_unloading(unload: pd.DataFrame,
                      windows: tuple[tuple[float, float], ...] | None = None) -> str:
    """Why the unloading is not quasi-static over ``windows`` (default: the windows next to
    p = 0 of :data:`lmpflow.post.jamming.C_WINDOWS_LOW`, 1e-6 <= p <= 3e-4): its median
    E_k/E_p there above :data:`lmpflow.post.jamming.DYNAMIC_EK_EP`, as
    :func:`lmpflow.post.jamming.coordination_quasistatic` decides; '' when it is quasi-static
    there or has no sample there."""
    from lmpflow.post import jamming

    windows = jamming.C_WINDOWS_LOW if windows is None else windows
    lo, hi = min(w[0] for w in windows), max(w[1] for w in windows)
    p, r = unload["p"].to_numpy(dtype=float), unload["ek_ep"].to_numpy(dtype=float)
    near = r[(p >= lo) & (p <= hi) & np.isfinite(r)]
    if not len(near) or float(np.median(near)) <= jamming.DYNAMIC_EK_EP:
        return ""
    return (f"median E_k/E_p = {float(np.median(near)):.2g} at {lo:g} <= p <= {hi:g}, "
            f"> {jamming.DYNAMIC_EK_EP:g}")


def _coordination(branch: pd.DataFrame, name: str, quasistatic: bool = False
                  ) -> dict[str, jamming.Estimate]:
    """C_J of one branch (z* -> p = 0) under the scene's rattler rule (``name``) and under
    each other rule whose z* the series has (``name_rule2``, ...); with ``quasistatic`` from
    the windows next to p = 0 (:func:`lmpflow.post.jamming.coordination_quasistatic`)."""
    from lmpflow.post import jamming

    p = branch["p"].to_numpy()

    def fit(z: np.ndarray, key: str) -> jamming.Estimate:
        if quasistatic:
            return jamming.coordination_quasistatic(p, z, branch["ek_ep"].to_numpy(), name=key)
        return jamming.coordination_at_jamming(p, z, name=key)

    z = branch["z_star"].to_numpy()
    out = {name: fit(z, name)}
    for key, col in RULE_COLUMNS.items():
        if col in branch and np.isfinite(branch[col]).any():
            zc = branch[col].to_numpy()  # the scene's own rule's column: the same fit
            out[f"{name}_{key}"] = (replace(out[name], name=f"{name}_{key}")
                                    if np.array_equal(zc, z, equal_nan=True)
                                    else fit(zc, f"{name}_{key}"))
    return out


def summarize(df: pd.DataFrame, stage_types: list[str], *, threshold: float = 1e-5,
              p_z: float = 0.022, mu: float = 0.1, rule: int | None = None,
              unload: pd.DataFrame | None = None) -> dict[str, Any]:
    """Jamming and p_z numbers of one run (see module doc); missing values are ``None``.

    ``unload`` defaults to the run's own decompression stages.
    """
    from lmpflow.post import jamming

    rule = rattler_rule(mu, rule)
    load = loading_branch(df, stage_types)
    if unload is None:
        unload = unloading_branch(df, stage_types)
    out: dict[str, Any] = {"threshold": threshold, "p_z": p_z, "n_samples": len(load),
                           "rattler_rule": f"iterated removal of particles with < {rule} "
                                           "contacts"}
    phi, p, r = load["phi"].to_numpy(), load["p"].to_numpy(), load["ek_ep"].to_numpy()
    kz = pz_crossing(p, p_z)
    if kz is None:
        out.update(phi_z=None, phi_z_err=None, ek_ep_z=None, ek_ep_z_err=None, z_z=None)
    else:
        phi_z, ek = float(phi[kz]), float(r[kz])
        if kz > 0 and p[kz] > p[kz - 1]:
            f = (p_z - p[kz - 1]) / (p[kz] - p[kz - 1])
            phi_z = float(phi[kz - 1] + f * (phi[kz] - phi[kz - 1]))
        near = r[(p >= 0.9 * p_z) & (p <= p_z * 1.0001) & np.isfinite(r)]
        spread = (float(np.subtract(*np.percentile(near, [84, 16])) / 2) if len(near) > 2
                  else None)
        out.update(phi_z=phi_z, phi_z_err=float(abs(phi[kz] - phi[max(kz - 1, 0)]) / 2),
                   ek_ep_z=ek, ek_ep_z_err=spread, z_z=float(load["z"][kz]))
    ests = estimators(load, unload, threshold=threshold)
    pj = _choose(ests, ("phi_J_unload", "phi_J_p0", "phi_J_energy"))
    on_load = _choose(ests, ("phi_J_p0", "phi_J_energy"))  # z* of loading at loading's phi_J
    if on_load is not None:
        ests["C_J_at_phi"] = jamming.coordination_at_phi(phi, load["z_star"].to_numpy(),
                                                         on_load)
    ests["C_J_at_phi_energy"] = jamming.coordination_at_phi(
        phi, load["z_star"].to_numpy(), ests["phi_J_energy"], name="C_J_at_phi_energy")
    impossible = ("" if pj is None or out["phi_z"] is None or pj.value < out["phi_z"] else
                  f"impossible: phi_J = {pj.value:.4f} at or past phi_z = {out['phi_z']:.4f}")
    out.update(_reported("phi_J", pj, impossible))
    cj = _choose(ests, ("C_J_p0_unload_low", "C_J_p0_unload", "C_J_p0", "C_J_at_phi")
                 if pj is not None and
                 pj.name == "phi_J_unload" else ("C_J_p0", "C_J_at_phi"))
    out.update(_reported("C_J", cj, "" if cj is None else jamming.implausible_c(cj, mu)))
    dyn = "" if not len(unload) else dynamic_unloading(unload)
    out["phi_J_note"] = (f"from an unloading that is dynamic next to p = 0 ({dyn}); "
                         "its p -> 0 fit uses 1e-4 <= p <= 1e-2 only (on the rate ladder "
                         "such unloadings, I_v <= 1e-3, gave phi_J_unload within 0.002 of "
                         "the chapter-protocol estimate, BENCHMARKS.md)"
                         if dyn and pj is not None and pj.name == "phi_J_unload" else "")
    fix = (" (a quasi-static unloading there, e.g. max_inertial <= 3e-5 below p = 2e-3 as "
           "preset accurate sets, gives C_J_p0_unload_low)")
    unl = ests.get("C_J_p0_unload")
    if not dyn or (cj is not None and cj.name == "C_J_p0_unload_low"):
        out["C_J_note"] = ""
    elif cj is not None and cj.name == "C_J_p0_unload":
        out["C_J_note"] = (f"from the unloading's windows 1e-4 <= p <= 1e-2: it is dynamic "
                           f"next to p = 0 ({dyn}), so C_J_p0_unload_low failed" + fix)
    else:
        out["C_J_note"] = (f"not from the unloading, dynamic next to p = 0 ({dyn}; "
                           f"C_J_p0_unload: {(unl.flag if unl is not None else '') or 'not run'})"
                           ": " + (f"{cj.name} instead" if cj is not None else "no C_J") + fix)
    if pj is not None and pj.value is not None and len(phi):
        k = int(np.searchsorted(np.maximum.accumulate(phi), pj.value))
        k = min(k, len(phi) - 1)
        out.update(z_J=float(load["z"][k]), z_star_J=float(load["z_star"][k]))
        law = jamming.fit_pressure_law(phi, load["z_star"].to_numpy(), p, pj.value)
        if law is not None:
            out.update({"lambda": law.lam, "lambda_err": law.lam_err, "gamma_p": law.gamma_p,
                        "gamma_p_err": law.gamma_p_err, "law_r2": law.r2})
    else:
        out.update(z_J=None, z_star_J=None)
    p0 = ests["phi_J_p0"]
    out["phi_J_extrap"], out["phi_J_extrap_err"] = p0.value, p0.err
    out["estimators"] = {k: e.as_dict() for k, e in ests.items()}
    return out


def summarize_cached(df: pd.DataFrame, stage_types: list[str], *, threshold: float = 1e-5,
                     p_z: float = 0.022, mu: float = 0.1, rule: int | None = None,
                     unload: pd.DataFrame | None = None) -> dict[str, Any]:
    """:func:`summarize`, computed once per input: kept under a digest of the series, the
    arguments and this package's code (:func:`lmpflow.io.output.cached_json`), so that a
    second ``summary`` or ``report`` of the same run reads it back instead of refitting."""
    kw: dict[str, Any] = {"threshold": threshold, "p_z": p_z, "mu": mu, "rule": rule}
    key = fingerprint(df, stage_types, unload, kw, code_version())
    return cached_json("summary", key, lambda: summarize(df, stage_types, unload=unload, **kw))


def prepared_from(scene: Scene) -> Path | None:
    """The run folder that wrote the restart file this run starts from, if it is an lmpflow
    run (``<run>/checkpoints/<name>.restart``): its loading branch is this run's."""
    first = scene.stages[0]
    if first.type != "restart" or not first.path:
        return None
    folder = Path(first.path).parent.parent
    return folder if is_run(folder) else None


def summarize_data(data: RunData, loading: RunData | None = None, *,
                   threshold: float = 1e-5, p_z: float | None = None) -> dict[str, Any]:
    """The summary of one run's data, as ``summary`` and ``report`` both give it: the
    loading branch, jamming point and p_z state from ``loading`` (the data of the run it was
    prepared from, :func:`prepared_from`) when given, else from the run itself; its own
    unloading; p_z the loading scene's checkpoint pressure unless given; mu and rattler rule
    the run's (:func:`summarize_cached`)."""
    scene = data.scene
    load_df, load_scene = ((data.series, scene) if loading is None
                           else (loading.series, loading.scene))
    res = summarize_cached(load_df, stage_types(load_scene), threshold=threshold,
                           p_z=default_p_z(load_scene) if p_z is None else p_z,
                           mu=scene.material.mu, rule=scene.output.rattler_min_contacts,
                           unload=unloading_branch(data.series, stage_types(scene)))
    res["loading_from"] = None if loading is None else str(loading.path)
    res["loading_warnings"] = loading_warnings(load_scene)
    return res


def loading_warnings(scene: Scene) -> list[str]:
    """The compressions of ``scene``'s loading (its stages before the first restart that is
    not its first stage: branch 0, where phi_z and E_k/E_p at p_z are read) that end above
    the quasi-static inertial number, :math:`I_v = \\dot\\varepsilon_v d
    \\sqrt{\\rho d/(p k_n)} > 10^{-3}` at their until_p (:meth:`Scene.fast_compressions`)."""
    from lmpflow.model.config import inertial_warning

    st = scene.stages
    end = next((i for i, s in enumerate(st) if i > 0 and s.type == "restart"), len(st))
    return [inertial_warning(st[i], i, i_v) for i, i_v in scene.fast_compressions() if i < end]


def stored_scene(run_dir: str | Path) -> Scene:
    """The scene a run stored in its HDF5 file, as a :class:`Scene` (no other file read;
    DamagedFileError naming the file when it is not one: :func:`lmpflow.io.store.scene_of`)."""
    return read_scene(run_dir)


def stage_types(scene: Scene) -> list[str]:
    return [s.type for s in scene.stages]


def default_p_z(scene: Scene) -> float:
    """until_p of the compression right before the first checkpoint, else 0.022."""
    st = scene.stages
    for i, s in enumerate(st):
        until = getattr(st[i - 1], "until_p", None) if i > 0 else None
        if s.type == "checkpoint" and until:
            return float(until)
    return 0.022


def unfinished(run_dir: str | Path) -> str | None:
    """Why the run in ``run_dir`` is not finished, from its ``state.json``: the stage and
    step it stopped in and how to resume it; None for a finished run, and for one without
    a state file (made outside ``lmpflow run``: nothing says it is unfinished)."""
    from lmpflow.io import runstate

    folder = RunFolder(Path(run_dir))
    state = folder.read_state()
    if state is None or state.get("status") == "finished":
        return None
    status = state.get("status")
    if status == "damaged":
        return f"its state file {folder.state} is damaged: whether it finished is unknown"
    try:
        names = [st.get("name", st.get("type")) for st in state["config"]["stages"]]
        index = int(state.get("stage_index", 0))
        stage = state.get("failed_stage") or (names[index] if index < len(names) else "end")
        where = f"stage {stage!r} (stage {min(index + 1, len(names))} of {len(names)})"
    except (KeyError, TypeError, ValueError, AttributeError):
        stage, where = None, "an unknown stage"
    step = state.get("failed_step", state.get("step"))
    at = f" at step {step}" if isinstance(step, int) and step >= 0 else ""
    resume = f"resume with: lmpflow run --resume --out {folder.path.resolve()}"
    if runstate.busy(folder.path):
        return f"still running: in {where}{at} at its last checkpoint"
    if status == "interrupted":
        return f"interrupted in {where}{at}; {resume}"
    if status == "failed":
        return f"failed in {where}{at}: {state.get('error', 'unknown error')}; {resume}"
    return f"stopped in {where} after its last checkpoint{at} (killed); {resume}"


WITHHELD = ("phi_J", "C_J")
"""The results a summary of an unfinished run does not give (:func:`withhold`)..."""
DERIVED = ("z_J", "z_star_J", "lambda", "lambda_err", "gamma_p", "gamma_p_err", "law_r2",
           "phi_J_extrap", "phi_J_extrap_err")
"""... nor what is read at its phi_J."""


def withhold(summary: dict[str, Any], why: str) -> dict[str, Any]:
    """Mark ``summary`` as that of an unfinished run (``why``: :func:`unfinished`): its
    ``unfinished`` key says why, phi_J and C_J (values, errors, estimators) are None with
    the reason as their flag, and so is what is read at phi_J (:data:`DERIVED`), so that no
    table shows a partial run's number as a result. The estimators keep their values (what
    the run had so far). In place; returned."""
    summary["unfinished"] = why
    summary.update({k: None for k in DERIVED if k in summary})
    short = why.split("; resume with")[0]  # the command is in ``unfinished``
    for key in WITHHELD:
        before = summary.get(f"{key}_flag")
        summary.update({key: None, f"{key}_err": None, f"{key}_estimator": None,
                        f"{key}_flag": f"unfinished run: {short}" + (f"; {before}" if before
                                                                     else "")})
    return summary


def _noise_path() -> Path:
    from lmpflow.model.presets import preset_dir

    return preset_dir() / NOISE_TABLE


def summarize_run(run_dir: str | Path, *, threshold: float = 1e-5, p_z: float | None = None,
                  write: bool = True) -> dict[str, Any]:
    """:func:`summarize` on a run folder; writes ``summary.json`` there when ``write``
    (atomically: a kill leaves the old file or the new one). A run started from another
    run's checkpoint (a sweep branch) takes that run's loading branch, as ``report`` does
    (:func:`summarize_data`), so both give one phi_J and C_J. An unfinished run's summary
    says so and gives no phi_J or C_J (:func:`withhold`).

    Raises
    ------
    DamagedFileError
        When the run's HDF5 file, its series or its stored scene is damaged (nothing is
        written).
    """
    run_dir = Path(run_dir)
    data = read_run(run_dir, snapshots=False)  # the HDF5 file, once, validated
    scene = data.scene
    prep = prepared_from(scene)  # a sweep branch: its loading is its prepare's, as in report
    # what this summary was computed from, stamped before it is read (lmpflow.io.output
    # .fresh_json: a later `summary` prints summary.json while they hold)
    inputs = [RunFolder(run_dir).h5, RunFolder(run_dir).state, _noise_path()]
    inputs += [] if prep is None else [RunFolder(prep).h5]
    files = stamps(inputs)
    res = summarize_data(data, None if prep is None else read_run(prep, snapshots=False),
                         threshold=threshold, p_z=p_z)
    why = unfinished(run_dir)
    if why is not None:
        withhold(res, why)
    add_noise(res, scene.material.mu, scene.particles.n)
    v = run_params(scene)
    res["run_name"] = (f"{scene.name}: mu={v['mu']:g}, window rate={v['strain_rate']:g}, "
                       f"N={v['n']}, seed={scene.particles.seed}")
    res["provenance"] = {"code": code_version(), "args": {"threshold": threshold, "p_z": p_z},
                         "files": files}
    if write:
        write_json(RunFolder(run_dir).summary, res, sort_keys=False)
    return res
