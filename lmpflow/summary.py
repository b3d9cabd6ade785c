"""Summarise a run: jamming point, state at p_z, by the chapter's definitions.

* ``phi_J``: the first phi on the loading branch (compression stages of branch 0) where
  ek_ep falls below ``threshold`` (chapter: 1e-5), interpolated in log(ek_ep) between samples.
* ``phi_J_extrap`` (and ``phi_J_extrap_err``): phi where a quadratic fitted to p(phi) on the
  loading branch, for ``fit_p[0] <= p <= fit_p[1]``, reaches p = 0
  (:func:`lmpflow.jamming.extrapolate_phi_j`).
* ``z_J``, ``z_star_J``: coordination at the sample where ``phi_J`` is found; ``C_J`` is
  ``z_star_J`` (the chapter's C, rattlers excluded), interpolated to phi_J.
* ``lambda``, ``gamma_p`` (with ``_err``): fit of eq. (12.7) on the loading branch above phi_J
  (:func:`lmpflow.jamming.fit_pressure_law`).
* ``phi_z``, ``ek_ep_z``: where p first reaches ``p_z`` on the loading branch (interpolated).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import jamming
from .store import read_attrs, read_series


def loading_branch(df: pd.DataFrame, stage_types: list[str]) -> pd.DataFrame:
    """Rows of branch 0 sampled during compression stages."""
    compress = [i for i, t in enumerate(stage_types) if t == "compress"]
    return df[(df["branch"] == 0) & df["stage"].isin(compress)].reset_index(drop=True)


def _crossing(y: np.ndarray, level: float, below: bool) -> int | None:
    hit = np.flatnonzero(y < level) if below else np.flatnonzero(y >= level)
    return int(hit[0]) if len(hit) else None


def summarize(df: pd.DataFrame, stage_types: list[str], *, threshold: float = 1e-5,
              p_z: float = 0.022, fit_p: tuple[float, float] = (1e-3, 1e-2)) -> dict[str, Any]:
    """Jamming and p_z numbers of one run (see module doc); missing values are ``None``."""
    load = loading_branch(df, stage_types)
    out: dict[str, Any] = {"threshold": threshold, "p_z": p_z, "fit_p": list(fit_p),
                           "n_samples": len(load)}
    phi, p, r = load["phi"].to_numpy(), load["p"].to_numpy(), load["ek_ep"].to_numpy()
    ok = np.isfinite(r) & (p > 0)
    k = _crossing(np.where(ok, r, np.inf), threshold, below=True)
    if k is None:
        out.update(phi_J=None, z_J=None, z_star_J=None, C_J=None,
                   phi_J_note=f"ek_ep never fell below {threshold:g} on the loading branch "
                              "(at fast rates the elastic baseline of ek_ep is ~rate^2)")
    else:
        phi_j = float(phi[k])
        if k > 0 and ok[k - 1] and r[k - 1] > 0 and r[k] > 0:
            f = (math.log(threshold) - math.log(r[k - 1])) / (math.log(r[k]) - math.log(r[k - 1]))
            phi_j = float(phi[k - 1] + f * (phi[k] - phi[k - 1]))
        c = load["z_star"].to_numpy()
        out.update(phi_J=phi_j, z_J=float(load["z"][k]), z_star_J=float(c[k]),
                   C_J=jamming.coordination_at(phi, c, phi_j))
        law = jamming.fit_pressure_law(phi, c, p, phi_j)
        if law is not None:
            out.update({"lambda": law.lam, "lambda_err": law.lam_err, "gamma_p": law.gamma_p,
                        "gamma_p_err": law.gamma_p_err, "law_r2": law.r2})
    ext = jamming.extrapolate_phi_j(phi, p, *fit_p)
    out["phi_J_extrap"], out["phi_J_extrap_err"] = ext if ext else (None, None)
    kz = _crossing(p, p_z, below=False)
    if kz is None:
        out.update(phi_z=None, ek_ep_z=None, z_z=None)
    else:
        phi_z, ek = float(phi[kz]), float(r[kz])
        if kz > 0 and p[kz] > p[kz - 1]:
            f = (p_z - p[kz - 1]) / (p[kz] - p[kz - 1])
            phi_z = float(phi[kz - 1] + f * (phi[kz] - phi[kz - 1]))
        out.update(phi_z=phi_z, ek_ep_z=ek, z_z=float(load["z"][kz]))
    return out


def stage_types(attrs: dict[str, Any]) -> list[str]:
    return [s["type"] for s in json.loads(attrs["config"])["stages"]]


def default_p_z(attrs: dict[str, Any]) -> float:
    """until_p of the compression right before the first checkpoint, else 0.022."""
    stages = json.loads(attrs["config"])["stages"]
    for i, s in enumerate(stages):
        if s["type"] == "checkpoint" and i > 0 and stages[i - 1].get("until_p"):
            return float(stages[i - 1]["until_p"])
    return 0.022


def summarize_run(run_dir: str | Path, *, threshold: float = 1e-5, p_z: float | None = None,
                  write: bool = True) -> dict[str, Any]:
    """:func:`summarize` on a run folder; writes ``summary.json`` there when ``write``."""
    run_dir = Path(run_dir)
    attrs = read_attrs(run_dir)
    res = summarize(read_series(run_dir), stage_types(attrs), threshold=threshold,
                    p_z=default_p_z(attrs) if p_z is None else p_z)
    if write:
        (run_dir / "summary.json").write_text(json.dumps(res, indent=1))
    return res
