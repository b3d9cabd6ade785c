"""Figures and tables in the chapter's layouts, from one or more analysed runs.

* ``fig12_1.png``: (a) p, (b) E_k/E_p, (d) C against phi on the loading branch, one curve per
  mu; (c) the scaled pressure p phi_J/(C phi) against -eps_v = ln(phi/phi_J), with phi_J by
  the energy criterion, or extrapolated (p -> 0) where the run never met it.
* ``fig12_2.png``: (a) E_k/E_p and (b) C against p in the window, one curve per mu;
  (c) contacts gained (GC, red) and lost (LC, blue) between snapshots on top of C (violet),
  frames A and B around the largest event; (d) the particles that gained (red) and lost
  (blue) contacts between A and B, in 3-D.
* ``fig12_3.png`` … ``fig12_6.png``: E_k/E_p against p in the window, one panel per mu, one
  curve per value of strain rate, k_t/k_n, gamma_n (with zoom-ins on the largest event) and
  gamma_t/gamma_n, coloured in the captions' order: red, grey, blue, green, brown, orange.
* ``table12_2.csv`` / ``.md``: mu, phi_J, C_J, phi_z, E_k/E_p at p_z, events in the window.
* ``events.csv`` (every event of every run) and ``events_per_window.csv`` (event counts in
  8 pressure bins of the window, one column per run).

The tables are ``.parquet`` instead of ``.csv`` with ``fmt="parquet"`` (the Markdown stays).

In every E_k/E_p panel the detected baseline is drawn dashed, event peaks are marked with a
triangle and undershoots are shaded, so that a reader sees what the detector counted.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.ticker
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lmpflow.io.export import changed_positions
from lmpflow.io.output import staged_folder
from lmpflow.io.tables import plus_minus
from lmpflow.io.tables import write_table as write_tables
from lmpflow.post.analysis import WINDOW_WIDTH, RunAnalysis, table
from lmpflow.post.jamming import scaled_pressure, strain
from lmpflow.post.transitions import counted, counts_per_window, largest

CAPTION_COLOURS = ("tab:red", "tab:grey", "tab:blue", "tab:green", "tab:brown", "tab:orange",
                   "tab:purple", "tab:olive")
"""The chapter's captions list their curves in this order of colours."""
MU_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple")
VIOLET = "darkviolet"

#: figure -> (parameter key, legend label format)
PARAMETER_FIGURES = {
    "fig12_3": ("strain_rate", r"$\dot\varepsilon_v = {:.0e}$"),
    "fig12_4": ("kt_over_kn", r"$k_t/k_n = {:g}$"),
    "fig12_5": ("gamma_n", r"$\gamma_n = {:g}$"),
    "fig12_6": ("gammat_over_gamman", r"$\gamma_t/\gamma_n = {:g}$"),
}


FIGURE_NAMES = ("fig12_1", "fig12_2", "fig12_3", "fig12_4", "fig12_5", "fig12_6")
#: The shipped study (``inputs/sweeps``) behind each chapter figure and table.
STUDY = {"fig12_1": "friction", "fig12_2": "friction", "fig12_3": "strain_rate",
         "fig12_4": "kt", "fig12_5": "gamma_n", "fig12_6": "gamma_t", "table12_2": "friction"}


def _mus(analyses: Sequence[RunAnalysis]) -> list[float]:
    return sorted({a.params["mu"] for a in analyses})


def _mu_colour(mus: list[float], mu: float) -> str:
    return MU_COLOURS[mus.index(mu) % len(MU_COLOURS)]


def draw_ek_ep(ax: Axes, a: RunAnalysis, colour: str, label: str,
               x: str = "p", annotate: bool = True) -> None:
    """E_k/E_p of the window against ``x`` with baseline, event peaks and undershoots."""
    w = a.window
    if w.empty:
        return
    xs = w[x].to_numpy()
    ax.plot(xs, w["ek_ep"], "-", lw=0.9, color=colour, label=label)
    if not annotate:
        return
    ax.plot(xs, a.transitions.baseline, "--", lw=0.9, color="k", alpha=0.6)
    for _, e in counted(a.events).iterrows():
        k = int(e["peak"])
        ax.plot(xs[k], w["ek_ep"].iloc[k], "v", color=colour, ms=6, mec="k", mew=0.5)
        if bool(e["undershoot"]):
            lo, hi = int(e["end"]), min(int(e["return_index"]), len(xs) - 1)
            ax.fill_between(xs[lo:hi + 1], w["ek_ep"].iloc[lo:hi + 1],
                            a.transitions.baseline[lo:hi + 1], color=colour, alpha=0.25, lw=0)


def _window_axes(ax: Axes, p_z: float) -> None:
    ax.set(xlabel="$p$", ylabel="$E_k/E_p$", yscale="log")
    ax.set_xlim(p_z, p_z + WINDOW_WIDTH)


def _p_z(analyses: Sequence[RunAnalysis]) -> float:
    return float(analyses[0].summary["p_z"])


def figure_12_1(analyses: Sequence[RunAnalysis], path: Path) -> Path:
    """Figure 12.1 (a-d) from the loading branches (see module doc)."""
    mus = _mus(analyses)
    p_z = _p_z(analyses)
    fig = Figure(figsize=(10, 8), constrained_layout=True)
    ax = fig.subplots(2, 2)
    for a in analyses:
        c, lab = _mu_colour(mus, a.params["mu"]), rf"$\mu = {a.params['mu']:g}$"
        ld = a.loading
        ax[0, 0].plot(ld["phi"], ld["p"], "-", lw=1, color=c, label=lab)
        ax[0, 1].plot(ld["phi"], ld["ek_ep"], "-", lw=0.8, color=c, label=lab)
        ax[1, 1].plot(ld["phi"], ld["z_star"], "-", lw=1, color=c, label=lab)
        phi_j = a.summary.get("phi_J")  # (c): the chosen estimator, where p -> 0
        if phi_j and 0 < phi_j < 1:
            above = ld[(ld["phi"] > phi_j) & (ld["z_star"] > 0) & (ld["p"] > 0)]
            x = np.concatenate([[0.0], strain(above["phi"], phi_j)])
            y = np.concatenate([[0.0], scaled_pressure(above["p"], above["phi"],
                                                       above["z_star"], phi_j)])
            ax[1, 0].plot(x, y, "-", lw=1, color=c, label=lab)
    for level in (p_z, p_z + WINDOW_WIDTH):
        ax[0, 0].axhline(level, ls=":", color="k", lw=0.8)
    ax[0, 0].set(xlabel=r"$\phi$", ylabel="$p$", title="(a)")
    ax[0, 1].axhline(1e-5, ls="--", color="gray", lw=0.8)
    ax[0, 1].set(xlabel=r"$\phi$", ylabel="$E_k/E_p$", yscale="log", title="(b)")
    ax[1, 0].set(xlabel=r"$-\varepsilon_v$", ylabel=r"$p\phi_J/(C\phi)$", title="(c)")
    ax[1, 1].set(xlabel=r"$\phi$", ylabel="$C$", title="(d)")
    for a_ in ax.flat:
        if a_.get_legend_handles_labels()[0]:
            a_.legend(fontsize=8)
    fig.savefig(path, dpi=130)
    return path


def _event_run(analyses: Sequence[RunAnalysis]) -> RunAnalysis:
    """The run closest to mu = 0.1 (the chapter's Fig. 12.2 c, d)."""
    return min(analyses, key=lambda a: (abs(np.log10(max(a.params["mu"], 1e-6)) + 1), a.label))


def figure_12_2(analyses: Sequence[RunAnalysis], path: Path) -> Path:
    """Figure 12.2 (a-d) from the windows and snapshots (see module doc)."""
    mus = _mus(analyses)
    p_z = _p_z(analyses)
    fig = Figure(figsize=(11, 8.5), constrained_layout=True)
    ax_a, ax_b = fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 2)
    ax_c, ax_d = fig.add_subplot(2, 2, 3), fig.add_subplot(2, 2, 4, projection="3d")
    for a in analyses:
        c, lab = _mu_colour(mus, a.params["mu"]), rf"$\mu = {a.params['mu']:g}$"
        draw_ek_ep(ax_a, a, c, lab)
        ax_b.plot(a.window["p"], a.window["z_star"], "-", lw=1, color=c, label=lab)
    _window_axes(ax_a, p_z)
    ax_a.set_title("(a)")
    ax_a.legend(fontsize=8)
    ax_b.set(xlabel="$p$", ylabel="$C$", title="(b)", xlim=(p_z, p_z + WINDOW_WIDTH))
    ax_b.legend(fontsize=8)
    a = _event_run(analyses)
    net = a.network
    branch = int(a.window["branch"].iloc[0]) if len(a.window) else 0
    nb = net[(net["branch"] == branch)] if len(net) else net
    ax_c.set(xlabel="$p$", ylabel="contacts gained / lost",
             title=rf"(c) $\mu = {a.params['mu']:g}$: GC (red), LC (blue), C (violet)")
    ax_d.set_title("(d) gained (red) and lost (blue) contacts, A to B")
    if len(nb):
        ax_c.plot(nb["p"], nb["gained"], ".-", color="tab:red", lw=0.8, ms=3, label="GC")
        ax_c.plot(nb["p"], nb["lost"], ".-", color="tab:blue", lw=0.8, ms=3, label="LC")
        tw = ax_c.twinx()
        tw.plot(nb["p"], nb["z_star"], "-", color=VIOLET, lw=1)
        tw.set_ylabel("$C$", color=VIOLET)
        ax_c.set_xlim(p_z, p_z + WINDOW_WIDTH)
        e = largest(a.events.dropna(subset=["snap_a"])) if "snap_a" in a.events else None
        pair = (int(e["snap_a"]), int(e["snap_b"])) if e is not None else _largest_change(nb)
        if e is None and pair is not None:  # said, not hidden: an empty panel looks broken
            ax_d.set_title("(d) no counted event: the largest change between snapshots, "
                           "A to B", fontsize=9)
        if pair is not None:
            ia, ib = pair
            for i, name in ((ia, "A"), (ib, "B")):
                ax_c.axvline(net.loc[i, "p"], color="k", lw=0.6, ls="--")
                ax_c.annotate(name, (net.loc[i, "p"], ax_c.get_ylim()[1]), ha="center",
                              va="bottom", fontsize=9)
            _draw_changes(ax_d, a, ia, ib)
        ax_c.legend(fontsize=8, loc="upper left")
    fig.savefig(path, dpi=130)
    return path


def _largest_change(net: pd.DataFrame) -> tuple[int, int] | None:
    """The consecutive snapshots (A, B) of one branch with the most contacts gained plus
    lost from A to B (a row's gained/lost count from the previous snapshot)."""
    if len(net) < 2:
        return None
    change = (net["gained"] + net["lost"]).iloc[1:]
    k = int(change.idxmax())
    return int(net.index[net.index.get_loc(k) - 1]), k


def _draw_changes(ax: Any, a: RunAnalysis, ia: int, ib: int) -> None:
    """Draw, on the 3-D axes ``ax`` (mpl_toolkits.mplot3d), the spheres that lost and gained
    contacts between snapshots ``ia`` and ``ib``."""
    got = changed_positions(a.run_dir, ia, ib)
    if got is None:
        ax.text2D(0.5, 0.5, "run stored no positions", transform=ax.transAxes, ha="center")
        return
    x, r, gc, lc = got
    x = x - x.min(axis=0)
    rest = (gc == 0) & (lc == 0)
    s = 20 * r**2
    ax.scatter(*x[rest].T, s=s[rest] * 0.3, color="lightgrey", alpha=0.15, lw=0)
    ax.scatter(*x[lc > 0].T, s=s[lc > 0], color="tab:blue", alpha=0.8, lw=0,
               label=f"lost ({int(lc.sum() // 2)} contacts)")
    ax.scatter(*x[gc > 0].T, s=s[gc > 0], color="tab:red", alpha=0.8, lw=0,
               label=f"gained ({int(gc.sum() // 2)} contacts)")
    ax.set(xlabel="x", ylabel="y", zlabel="z")
    ax.legend(fontsize=8, loc="upper left")


def figure_parameter(analyses: Sequence[RunAnalysis], key: str, fmt: str, path: Path,
                     zoom: bool = False) -> Path:
    """One panel per mu, one curve per value of ``key`` (caption colour order)."""
    mus = _mus(analyses)
    p_z = _p_z(analyses)
    values = sorted({a.params[key] for a in analyses})
    if key == "strain_rate":
        values = values[::-1]  # the caption lists 1e-6 first
    rows = 2 if zoom else 1
    fig = Figure(figsize=(4.6 * len(mus), 3.8 * rows), constrained_layout=True)
    ax = fig.subplots(rows, len(mus), squeeze=False)
    letters = "abcdefghijkl"
    for col, mu in enumerate(mus):
        runs = sorted((a for a in analyses if a.params["mu"] == mu),
                      key=lambda a: values.index(a.params[key]))
        for a in runs:
            colour = CAPTION_COLOURS[values.index(a.params[key]) % len(CAPTION_COLOURS)]
            for r in range(rows):
                draw_ek_ep(ax[r, col], a, colour, fmt.format(a.params[key]))
        for r in range(rows):
            _window_axes(ax[r, col], p_z)
            ax[r, col].set_title(f"({letters[r * len(mus) + col]}) " + rf"$\mu = {mu:g}$")
        ax[0, col].legend(fontsize=7)
        if zoom:
            _zoom(ax[1, col], runs)
    fig.savefig(path, dpi=130)
    return path


def _zoom(ax: Axes, runs: list[RunAnalysis]) -> None:
    """Zoom on the largest event of these runs: from its onset over a few decay lengths."""
    best = largest(pd.concat([a.events for a in runs], ignore_index=True))
    if best is None:
        return
    rate = best["decay_rate_p"]
    span = 12.0 / rate if np.isfinite(rate) and rate > 0 else 0.3 * WINDOW_WIDTH
    lo, hi = ax.get_xlim()  # the window
    left = max(lo, best["p_onset"] - 0.1 * span)
    ax.set_xlim(left, min(hi, left + 1.1 * span))
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
    ax.set_title(ax.get_title() + " (zoom)")


def draw(name: str, analyses: Sequence[RunAnalysis], path: Path) -> Path:
    """Chapter figure ``name`` (one of :data:`FIGURE_NAMES`) into ``path``."""
    if name == "fig12_1":
        return figure_12_1(analyses, path)
    if name == "fig12_2":
        return figure_12_2(analyses, path)
    key, fmt = PARAMETER_FIGURES[name]
    return figure_parameter(analyses, key, fmt, path, zoom=name == "fig12_5")


def _flag(row: pd.Series, name: str) -> str:
    """The flag of the estimator ``row`` reports as ``name`` (its ``NAME_estimator``)."""
    est = row.get(f"{name}_estimator")
    flag = row.get(f"{est}_flag") if est else None
    return "" if flag is None or flag == "not run" or (isinstance(flag, float) and
                                                       not np.isfinite(flag)) else str(flag)


def write_table(analyses: Sequence[RunAnalysis], out: Path, fmt: str = "csv"
                ) -> tuple[Path, Path]:
    """Table 12.2 as CSV or Parquet (every estimator, with errors) and Markdown (the chosen
    ones, the estimator named, any flag)."""
    t = table(list(analyses))
    csv, md = write_tables(t, out / "table12_2", fmt), out / "table12_2.md"
    rows = []
    for _, r in t.iterrows():
        rows.append({
            "μ": f"{r['mu']:g}",
            "φ_J": plus_minus(r["phi_J"], r["phi_J_err"], 4, _flag(r, "phi_J")),
            "φ_J from": r["phi_J_estimator"] or "–",
            "C_J": plus_minus(r["C_J"], r["C_J_err"], 2, _flag(r, "C_J")),
            "C_J from": r["C_J_estimator"] or "–",
            "φ_z": plus_minus(r["phi_z"], r["phi_z_err"], 4),
            "E_k/E_p at p_z": (f"{r['ek_ep_z']:.3g}" if r["ek_ep_z"] is not None and
                               np.isfinite(r["ek_ep_z"]) else "–"),
            "energy criterion φ_J": plus_minus(r["phi_J_energy"], r["phi_J_energy_err"], 4) + (
                " (rate-contaminated)" if str(r["phi_J_energy_flag"]).startswith("rate-cont")
                else ""),
            "events in window": r["events_window"], "window rate": f"{r['strain_rate']:g}",
            "flags": r["flags"] or "", "run": r["run"]})
    md.write_text(pd.DataFrame(rows).to_markdown(index=False) + "\n\nEstimators: "
                  "phi_J_unload / phi_J_p0 = p -> 0 fit on unloading / loading "
                  "(median over pressure windows, error = bootstrap and window spread); "
                  "phi_J_energy = first E_k/E_p < 1e-5 on loading; C_J_p0 = z* -> p = 0 "
                  "(scene's rattler rule), C_J_at_phi = z* at phi_J. All estimators: "
                  f"{csv.name}.\n")
    return csv, md


def write_report(analyses: Sequence[RunAnalysis], out: str | Path, fmt: str = "csv"
                 ) -> list[Path]:
    """All figures and tables (as ``fmt``: csv or parquet) into the folder ``out``; returns
    the written paths.

    The report is built whole beside ``out`` and then moved in
    (:func:`lmpflow.io.output.staged_folder`): an existing folder's other files stay, its
    earlier report files are replaced, each atomically; on an error nothing is written.

    Raises
    ------
    ConfigError
        ``out`` is a file, or cannot be written (named).
    DamagedFileError
        A run's snapshots, read for Figure 12.2(d), are damaged.
    """
    out = Path(out)
    with staged_folder(out) as tmp:
        paths = _write_report(analyses, tmp, fmt)
    return [out / p.name for p in paths]


def _write_report(analyses: Sequence[RunAnalysis], out: Path, fmt: str) -> list[Path]:
    paths = [draw(name, analyses, out / f"{name}.png") for name in FIGURE_NAMES]
    paths.extend(write_table(analyses, out, fmt))
    p_z = _p_z(analyses)
    edges = np.linspace(p_z, p_z + WINDOW_WIDTH, 9)
    counts = pd.DataFrame({"p_lo": edges[:-1], "p_hi": edges[1:]})
    for a in analyses:
        counts[a.label] = counts_per_window(a.events, edges)
    paths.append(write_tables(counts, out / "events_per_window", fmt))
    events = [a.events.assign(run=a.label, mu=a.params["mu"]) for a in analyses
              if len(a.events)]
    if events:
        paths.append(write_tables(pd.concat(events, ignore_index=True), out / "events", fmt))
    return paths
