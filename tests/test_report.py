"""Analysis of real lmpflow runs: dump-derived contacts equal LAMMPS's, the report draws all."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from lmpflow import cli
from lmpflow.io import dumps, store
from lmpflow.model import config
from lmpflow.post.analysis import analyse_run
from lmpflow.simulate import runner

RATE = 2e-3
DT = 0.0037


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """N = 200: gas, load to p = 2e-3, checkpoint, restart branch, slow window, relax."""
    out = tmp_path_factory.mktemp("report") / "run"
    raw = {"name": "small", "particles": {"n": 200, "seed": 5},
           "output": {"sample_every": 250, "contacts_every": 500, "dump_every": 500},
           "stages": [{"type": "generate", "phi": 0.3, "velocity": 0.01},
                      {"type": "compress", "name": "gas", "strain_rate": 1e-2, "until_phi": 0.55},
                      {"type": "compress", "name": "load", "strain_rate": RATE,
                       "until_p": 2e-3},
                      {"type": "checkpoint", "name": "pz"},
                      {"type": "restart", "name": "branch", "checkpoint": "pz"},
                      {"type": "compress", "name": "window", "strain_rate": 2e-4,
                       "until_p": 6e-3},
                      {"type": "relax", "name": "rest", "max_steps": 2000}]}
    runner.run(config.from_dict(raw), out, progress=False)
    return out


def _by_key(id1, id2, delta) -> dict[int, float]:
    keys = np.minimum(id1, id2).astype(np.int64) * 2**32 + np.maximum(id1, id2)
    return dict(zip(keys.tolist(), np.asarray(delta).tolist()))


def test_dump_contacts_equal_the_contacts_lammps_reported(small_run):
    """Same pairs and overlaps at every common step: to round-off where the box is still
    (relax), and to L*rate*dt/3 under fix deform, where LAMMPS evaluates pair/local with
    ghost images from before the end-of-step remap (a pair may then differ only if its
    overlap is inside that tolerance)."""
    snaps = {int(s["step"]): s for s in store.iter_snapshots(small_run)}
    stage_rate = {1: 1e-2, 2: RATE, 5: 2e-4, 6: 0.0}
    compared = {"still": 0, "deforming": 0}
    for fr in dumps.read_dump(small_run / "dump.lammpstrj"):
        s = snaps.get(fr.step)
        if s is None:
            continue
        i, j, delta, _ = dumps.find_contacts(fr.x, fr.radius, s["box"])
        mine = _by_key(fr.ids[i], fr.ids[j], delta)
        theirs = _by_key(s["id1"], s["id2"], s["delta_n"])
        assert len(mine) == len(i) and len(theirs) == len(s["id1"])  # no duplicates
        rate = stage_rate[int(s["stage"])]
        tol = 1e-12 if rate == 0 else fr.box.max() * rate * DT / 3 * 1.2
        for k in set(mine) ^ set(theirs):
            assert mine.get(k, theirs.get(k)) <= tol, (fr.step, k)
        common = set(mine) & set(theirs)
        assert common, fr.step
        err = max(abs(mine[k] - theirs[k]) for k in common)
        assert err <= tol, (fr.step, err, tol)
        if rate == 0:
            assert set(mine) == set(theirs)
        compared["still" if rate == 0 else "deforming"] += 1
    assert compared["still"] >= 3 and compared["deforming"] >= 20


def test_the_analysis_reads_a_run_once_and_computes_on_its_data(small_run, monkeypatch):
    """analyse_run opens the run's HDF5 file once (it opened it 4-6 times, and twice more
    per event); analyse on the loaded RunData, without files, gives the same analysis."""
    from lmpflow.post.analysis import analyse

    opened = []
    real = store.open_h5

    def counting(path, mode):
        opened.append(Path(path).name)
        return real(path, mode)

    monkeypatch.setattr(store, "open_h5", counting)
    a = analyse_run(small_run)
    assert opened == ["observables.h5"]
    data = store.read_run(small_run)
    monkeypatch.setattr(store, "open_h5", None)  # no file from here on
    b = analyse(data)
    pd.testing.assert_frame_equal(a.window, b.window)
    pd.testing.assert_frame_equal(a.network, b.network)
    pd.testing.assert_frame_equal(a.events, b.events)
    assert a.summary == b.summary and len(data.snapshots) == len(a.network) > 5


def test_analysis_of_a_real_run(small_run):
    a = analyse_run(small_run)
    assert a.params["mu"] == 0.1 and a.params["strain_rate"] == 2e-4
    assert a.window["stage"].eq(5).all() and a.window["p"].iloc[-1] >= 6e-3
    assert len(a.transitions.baseline) == len(a.window)
    # the network series reproduces the sampled coordination at the same steps
    series = store.read_series(small_run).drop_duplicates("step", keep="last")
    merged = a.network.merge(series, on="step", suffixes=("", "_series"))
    assert len(merged) >= 20
    np.testing.assert_allclose(merged["z"], merged["z_series"])
    np.testing.assert_allclose(merged["z_star"], merged["z_star_series"])
    # the jamming numbers, computed here from the loading branch (branch 0, the compressions
    # gas and load) of the series: this 200-sphere run's z* -> p = 0 fit fails (error 0.39 >
    # 0.3), so C_J is z* interpolated in phi at phi_J_p0, with phi_J -/+ its error and half
    # the jump of z* there as its uncertainty (> 0.3: flagged)
    s, ests = a.summary, a.summary["estimators"]
    load = series[(series["branch"] == 0) & series["stage"].isin([1, 2])]
    phi, p, zs = (load[c].to_numpy() for c in ("phi", "p", "z_star"))
    assert np.all(np.diff(phi) > 0)
    assert "C_J_p0_unload" not in ests  # this run has no unloading
    assert ests["C_J_p0"]["value"] is None and "uncertainty" in ests["C_J_p0"]["flag"]
    pj, pj_err = s["phi_J"], s["phi_J_err"]
    assert s["phi_J_estimator"] == "phi_J_p0" and 0 < pj_err < 0.01
    assert s["C_J_estimator"] == "C_J_at_phi"
    at = [float(np.interp(pj + d, phi, zs)) for d in (0.0, -pj_err, pj_err)]
    k = int(np.searchsorted(phi, pj))
    err = max(abs(at[1] - at[0]), abs(at[2] - at[0]), abs(zs[k] - zs[k - 1]) / 2)
    assert s["C_J"] == pytest.approx(at[0], rel=1e-12)
    assert s["C_J_err"] == pytest.approx(err, rel=1e-12) and err > 0.3
    assert "uncertainty above 0.3" in s["C_J_flag"]
    # phi_J before the pressure reaches p_z (phi at p = p_z, interpolated here)
    kz = int(np.flatnonzero(p >= s["p_z"])[0])
    phi_z = phi[kz - 1] + (s["p_z"] - p[kz - 1]) / (p[kz] - p[kz - 1]) * (phi[kz] - phi[kz - 1])
    assert s["phi_z"] == pytest.approx(phi_z, rel=1e-12) and pj < phi_z
    assert s["phi_J_flag"] == ""  # no "impossible: phi_J at or past phi_z"


def _data_artists(ax) -> int:
    """Lines with two finite points or more, and non-empty scatter/fill collections."""
    n = 0
    for line in ax.get_lines():
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        n += int(np.isfinite(x).sum() >= 2 and np.isfinite(y).sum() >= 2)
    for c in ax.collections:
        offs = c.get_offsets() if hasattr(c, "get_offsets") else []
        n += int(len(offs) > 0 or len(c.get_paths()) > 0)
    return n


def test_report_writes_every_figure_and_table(small_run, tmp_path, monkeypatch):
    """Every figure is drawn with data in every panel, labelled axes (empty axes fail), and
    the tables hold the run's row."""
    from matplotlib.figure import Figure

    drawn: dict[str, Figure] = {}
    save = Figure.savefig

    def spy(fig, path, *args, **kwargs):
        drawn[Path(path).name] = fig
        return save(fig, path, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    res = CliRunner().invoke(cli.main, ["report", str(small_run.parent), "--out",
                                        str(tmp_path / "rep")])
    assert res.exit_code == 0, res.output
    names = {p.name for p in (tmp_path / "rep").iterdir()}
    assert {f"fig12_{k}.png" for k in range(1, 7)} | {"table12_2.csv", "table12_2.md",
                                                    "events_per_window.csv"} <= names
    assert set(drawn) == {f"fig12_{k}.png" for k in range(1, 7)}
    for name, fig in drawn.items():
        panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
        assert panels, name
        for ax in panels:
            where = f"{name}: panel {ax.get_title() or ax.get_label()!r}"
            assert _data_artists(ax) >= 1, f"{where} draws no data"
            twin = not ax.xaxis.get_visible()  # a twinx: its x axis is its sibling's
            assert (twin or ax.get_xlabel()) and ax.get_ylabel(), f"{where}: unlabelled axes"
    table = pd.read_csv(tmp_path / "rep" / "table12_2.csv")
    assert len(table) == 1 and table["mu"].iloc[0] == 0.1
    assert table["phi_z"].iloc[0] == pytest.approx(analyse_run(small_run).summary["phi_z"])
    md = (tmp_path / "rep" / "table12_2.md").read_text()
    assert "φ_J" in md and "0.1" in md


def test_analyze_cli_on_a_dump(small_run, tmp_path):
    res = CliRunner().invoke(cli.main, ["analyze", str(small_run / "dump.lammpstrj"),
                                        "--log", str(small_run / "log.lammps"), "--dt", str(DT),
                                        "--out", str(tmp_path / "an")])
    assert res.exit_code == 0, res.output
    import pandas as pd

    df = pd.read_csv(tmp_path / "an" / "series.csv")
    assert {"phi", "p", "ek_ep", "z", "gained", "lost", "baseline", "v_lf_phi"} <= set(df)
    ok = df["v_lf_phi"].notna()
    np.testing.assert_allclose(df["phi"][ok], df["v_lf_phi"][ok], rtol=1e-9)


@pytest.mark.parametrize("args, key", [(["--factor", "0.5"], "factor"),
                                        (["--kn", "-1"], "--kn")])
def test_analyze_refuses_bad_input_before_writing(small_run, tmp_path, args, key):
    out = tmp_path / "an"
    res = CliRunner().invoke(cli.main, ["analyze", str(small_run / "dump.lammpstrj"),
                                        "--out", str(out), *args])
    assert res.exit_code == 2 and key in res.output and not out.exists()


def test_report_without_runs_is_refused(tmp_path):
    res = CliRunner().invoke(cli.main, ["report", str(tmp_path), "--out", str(tmp_path / "r")])
    assert res.exit_code == 2 and "no lmpflow runs" in res.output


def test_reproduce_names_the_allowed_figures():
    import lmpflow

    with pytest.raises(lmpflow.ConfigError, match="figure 'fig12_9': unknown; allowed"):
        lmpflow.reproduce("fig12_9")


def test_an_exported_snapshot_opens_in_mdanalysis_with_its_flags(small_run, tmp_path):
    """Issue 13 item 4: `lmpflow export` writes the contact changes between two snapshots as
    a LAMMPS dump; MDAnalysis's LAMMPS DumpReader (the format's reference reader here: OVITO
    and ParaView read the same file) gives every particle, inside the periodic box, with the
    radius and the gained/lost counts computed independently from the id pairs."""
    from MDAnalysis.coordinates.LAMMPS import DumpReader

    n = store.snapshot_count(small_run)
    a_i, b_i = n - 4, n - 1
    out = tmp_path / "changes.dump"
    res = CliRunner().invoke(cli.main, ["export", str(small_run), "--out", str(out),
                                        "--snapshots", str(a_i), str(b_i)])
    assert res.exit_code == 0, res.output
    ts = DumpReader(str(out), additional_columns=["radius", "gained", "lost"])[0]
    b = store.read_snapshot(small_run, b_i)
    assert ts.n_atoms == len(b["x"]) == 200
    np.testing.assert_allclose(ts.dimensions[:3], b["box"], rtol=1e-6)
    assert np.all(ts.positions >= 0) and np.all(ts.positions <= ts.dimensions[:3] + 1e-4)
    np.testing.assert_allclose(ts.data["radius"], store.read_radii(small_run), rtol=1e-6)
    a = store.read_snapshot(small_run, a_i)

    def pairs(s):
        return {(min(i, j), max(i, j)) for i, j in zip(s["id1"].tolist(), s["id2"].tolist())}

    gained, lost = pairs(b) - pairs(a), pairs(a) - pairs(b)
    assert gained or lost  # the window changes contacts over three snapshots
    for flags, changed in (("gained", gained), ("lost", lost)):
        want = np.zeros(200, dtype=int)
        for i, j in changed:
            want[i - 1] += 1
            want[j - 1] += 1
        np.testing.assert_array_equal(ts.data[flags].astype(int), want)
    bad = CliRunner().invoke(cli.main, ["export", str(small_run), "--out", str(tmp_path / "x"),
                                        "--snapshots", "0", str(n)])
    assert bad.exit_code == 2 and f"allowed 0 to {n - 1}" in bad.output
    assert not (tmp_path / "x").exists()


def test_tables_as_parquet_keep_every_value_and_dtype(small_run, tmp_path):
    """`lmpflow tables --format parquet` round-trips the HDF5 series bit for bit (dtypes
    included), and its network and events equal the analysis'; CSV gives the same values."""
    import pandas as pd

    from lmpflow.io.store import read_series
    from lmpflow.post.analysis import analyse_run

    for fmt in ("parquet", "csv"):
        res = CliRunner().invoke(cli.main, ["tables", str(small_run), "--out",
                                            str(tmp_path / fmt), "--format", fmt])
        assert res.exit_code == 0, res.output
        assert sorted(p.name for p in (tmp_path / fmt).iterdir()) == [
            f"{n}.{fmt}" for n in ("events", "network", "series")]
    series, a = read_series(small_run), analyse_run(small_run)
    got = pd.read_parquet(tmp_path / "parquet" / "series.parquet")
    pd.testing.assert_frame_equal(got, series)  # exact: values and dtypes
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "parquet" / "network.parquet"),
                                  a.network.reset_index(drop=True), check_dtype=False)
    ev = pd.read_parquet(tmp_path / "parquet" / "events.parquet")
    assert len(ev) == len(a.events) and list(ev.columns) == list(a.events.columns)
    csv = pd.read_csv(tmp_path / "csv" / "series.csv")
    np.testing.assert_allclose(csv[["phi", "p", "ek_ep"]], series[["phi", "p", "ek_ep"]],
                               rtol=1e-15)


def test_report_and_analyze_as_parquet(small_run, tmp_path):
    import pandas as pd

    res = CliRunner().invoke(cli.main, ["report", str(small_run.parent), "--out",
                                        str(tmp_path / "rep"), "--format", "parquet"])
    assert res.exit_code == 0, res.output
    names = {p.name for p in (tmp_path / "rep").iterdir()}
    assert {"table12_2.parquet", "table12_2.md", "events_per_window.parquet"} <= names
    assert not any(n.endswith(".csv") for n in names)
    t = pd.read_parquet(tmp_path / "rep" / "table12_2.parquet")
    assert len(t) == 1 and {"mu", "phi_J", "phi_J_err", "phi_J_estimator"} <= set(t)
    assert "table12_2.parquet" in (tmp_path / "rep" / "table12_2.md").read_text()
    res = CliRunner().invoke(cli.main, ["analyze", str(small_run / "dump.lammpstrj"),
                                        "--out", str(tmp_path / "an"), "--format", "parquet"])
    assert res.exit_code == 0, res.output
    df = pd.read_parquet(tmp_path / "an" / "series.parquet")
    assert df["step"].dtype.kind == "i" and {"phi", "z", "baseline"} <= set(df)
    res = CliRunner().invoke(cli.main, ["analyze", str(small_run / "dump.lammpstrj"),
                                        "--out", str(tmp_path / "x"), "--format", "xlsx"])
    assert res.exit_code == 2 and "csv" in res.output and "parquet" in res.output
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("value, err, flag, shown", [
    (0.6613, 0.0003, "", "0.6613 ± 0.0003"),
    (4.59, 1.09, "", "4.6 ± 1.1"),            # leading 1: two digits of the error
    (0.6314, 0.00046, "", "0.6314 ± 0.0005"),
    (3.58, 0.26, "", "3.58 ± 0.26"),
    (0.7051, 3e-6, "", "0.705100 ± 0.000003"),  # never "± 0.0000"
    (0.7051, 0.0, "", "0.7051"),
    (0.0, 0.0, "failed: fewer than 2 windows", "– (failed: fewer than 2 windows)"),
    (float("nan"), 0.1, "", "–"),
    (0.6613, 0.00096, "", "0.6613 ± 0.0010"),   # rounded up to 1.0e-3: two digits
    (0.66134, 0.000996, "", "0.6613 ± 0.0010"),
    (1234.5, 250.0, "", "1230 ± 250"),
    (12.3, 1e-12, "", "12.3000000 ± <1e-07"),
])
def test_table_numbers_follow_their_uncertainty(value, err, flag, shown):
    """Table 12.2's cells: a value to its error's precision, and a flagged value without an
    error (a failed fit's 0.00 ± 0.00) as "–" with the reason."""
    from lmpflow.io.tables import plus_minus

    assert plus_minus(value, err, 4, flag) == shown
