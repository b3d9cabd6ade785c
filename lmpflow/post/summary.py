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

import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from lmpflow.io.folder import RunFolder, write_json
from lmpflow.io.output import cached_json, code_version, fingerprint
from lmpflow.io.store import read_run, read_scene
from lmpflow.io.store import scene_of as scene_of  # re-exported: the store validates it
from lmpflow.model.config import Scene, rattler_rule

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
    out.update(_coordination(load, "C_J_p0"))
    return out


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


NOISE_KEYS = ("phi_J", "C_J", "phi_z")
"""The reported results that carry their realisation noise (:func:`add_noise`)."""
NOISE_TABLE = "seed_spread.csv"
"""The seed-to-seed spread per estimator, mu and N, in the shipped ``inputs/presets`` (from the
rate ladder's seeds: ``benchmarks/noise/seed_spread.py``, ``benchmarks/noise/seed_spread.md``)."""


def noise_table(path: str | Path | None = None) -> pd.DataFrame:
    """The table of seed-to-seed spread (:data:`NOISE_TABLE`, or ``path``): one row per
    (quantity, mu, n) with its realisation sd ``sd`` (NaN where too few packings), effective
    ``dof`` and, in the shipped table, the raw pooled seed sd ``sd_seeds`` and the runs' mean
    fit variance ``mean_fit_var`` it was corrected by (``benchmarks/noise/seed_spread.py``)."""
    if path is None:
        from lmpflow.model.presets import preset_dir

        path = preset_dir() / NOISE_TABLE
    return pd.read_csv(path)


def realisation_noise(estimator: str, mu: float, n: int,
                      table: pd.DataFrame | None = None) -> tuple[float | None, str]:
    r"""The realisation sd of ``estimator`` for ``mu`` and ``n`` spheres, and where it comes from.

    The table's ``sd`` is the seed spread with the fit scatter taken out once,

    .. math::

        \sigma_\mathrm{real} = \sqrt{\max(s_\mathrm{seeds}^2 - \overline{e^2},\, 0)},

    :math:`s_\mathrm{seeds}` the pooled sd of the fitted values over seeds and
    :math:`\overline{e^2}` those runs' mean squared fit error (a fitted value scatters by its
    packing and by its fit).

    Returns
    -------
    tuple of (float or None, str)
        ``(sd, note)``. At a measured N its measured sd; a cell measured with too few packings
        (``dof`` < 2, ``sd`` NaN) gives None and says so; between two measured sizes the sd
        interpolated in log sd against log N; outside them (or for an estimator or mu not
        measured) None, the note saying so and, off the sizes, the N^-1/2 guess from the
        nearest measured N (not applied).
    """
    t = noise_table() if table is None else table
    every = t[(t["quantity"] == estimator) & np.isclose(t["mu"], mu, rtol=1e-9, atol=1e-12)]
    where = f"mu = {mu:g}, the rate ladder's seeds ({NOISE_TABLE})"
    here = every[(every["n"] == n) & ~np.isfinite(every["sd"].astype(float))]
    if not here.empty:
        r = here.iloc[0]
        why = r["note"] if "note" in r and isinstance(r["note"], str) and r["note"] else (
            f"dof {int(r['dof'])} < 2")
        return None, (f"realisation noise of {estimator} at N = {n}, {where}: too few "
                      f"packings ({why})")
    rows = every[np.isfinite(every["sd"].astype(float))].sort_values("n")
    if rows.empty:
        return None, (f"realisation noise of {estimator} not measured at mu = {mu:g} "
                      f"({NOISE_TABLE})")
    sizes, sd = rows["n"].to_numpy(int), rows["sd"].to_numpy(float)
    if n in sizes:
        r = rows[rows["n"] == n].iloc[0]
        return float(r["sd"]), (f"seed-to-seed sd of {estimator} measured at N = {n}, "
                                f"{where} (dof {int(r['dof'])})")
    if sizes[0] < n < sizes[-1] and (sd > 0).all():
        k = int(np.searchsorted(sizes, n))
        f = (math.log(n) - math.log(sizes[k - 1])) / (math.log(sizes[k]) - math.log(sizes[k - 1]))
        v = math.exp((1 - f) * math.log(sd[k - 1]) + f * math.log(sd[k]))
        return v, (f"seed-to-seed sd of {estimator} interpolated (log-log) between N = "
                   f"{sizes[k - 1]} and {sizes[k]}, {where}")
    near = int(np.argmin(np.abs(np.log(sizes) - math.log(max(n, 1)))))
    guess = sd[near] * math.sqrt(sizes[near] / max(n, 1))
    return None, (f"realisation noise not measured at N = {n} (measured at N = "
                  f"{', '.join(map(str, sizes))}, {where}); N^-1/2 from N = {sizes[near]} "
                  f"would give {guess:.2g}, not applied")


def add_noise(summary: dict[str, Any], mu: float, n: int,
              table: pd.DataFrame | None = None) -> dict[str, Any]:
    r"""Give each reported result of :data:`NOISE_KEYS` its realisation noise.

    Writes ``<key>_noise`` (:math:`\sigma_\mathrm{real}`, the seed-to-seed sd of its
    estimator at this mu and N with the fit scatter taken out, :func:`realisation_noise`;
    None where not measured), ``<key>_noise_note`` (where it comes from, or why there is none)
    and ``<key>_err_total``,

    .. math::

        e_\mathrm{total} = \sqrt{e^2 + \sigma_\mathrm{real}^2},

    :math:`e` the run's own fit error ``<key>_err``: the uncertainty of this one packing as a
    sample of its protocol's ensemble, the fit error counted once. None without a noise, and
    None when the fit error is missing (a failed or flagged estimate), the note then saying
    why (a total from the noise alone would pass for a complete error bar). A result that is
    None gets none. In place; returned.
    """
    missing = ""
    try:
        t: pd.DataFrame | None = noise_table() if table is None else table
    except OSError as exc:  # a source tree without it
        t, missing = None, f"no table of realisation noise ({exc})"
    for key in NOISE_KEYS:
        value = summary.get(key)
        if value is None:
            continue
        est = summary.get(f"{key}_estimator") or key
        sd, note = (None, missing) if t is None else realisation_noise(est, mu, n, t)
        fit = summary.get(f"{key}_err")
        total = None
        if sd is not None:
            if fit is None or not math.isfinite(float(fit)):
                flag = summary.get(f"{key}_flag")
                note += (f"; no {key}_err_total: the fit error {key}_err is missing"
                         + (f" ({flag})" if flag else ""))
            else:
                total = float(math.hypot(float(fit), sd))
        summary[f"{key}_noise"] = sd
        summary[f"{key}_noise_note"] = note
        summary[f"{key}_err_total"] = total
    return summary


def summarize_run(run_dir: str | Path, *, threshold: float = 1e-5, p_z: float | None = None,
                  write: bool = True) -> dict[str, Any]:
    """:func:`summarize` on a run folder; writes ``summary.json`` there when ``write``
    (atomically: a kill leaves the old file or the new one). An unfinished run's summary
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
    res = summarize_cached(data.series, stage_types(scene), threshold=threshold,
                           p_z=default_p_z(scene) if p_z is None else p_z,
                           mu=scene.material.mu, rule=scene.output.rattler_min_contacts)
    why = unfinished(run_dir)
    if why is not None:
        withhold(res, why)
    add_noise(res, scene.material.mu, scene.particles.n)
    if write:
        write_json(RunFolder(run_dir).summary, res, sort_keys=False)
    return res
