r"""A run's realisation noise: the seed-to-seed spread of each estimator at a mu and N, from
the rate ladder's seeds (``inputs/presets/seed_spread.csv``), and the total error bar of a
run's result, its fit error and that spread in quadrature (:func:`add_noise`).

.. math::  e_\mathrm{total} = \sqrt{e^2 + \sigma_\mathrm{real}^2}
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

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
