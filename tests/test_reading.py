"""Reading at the speed of reading (issue 31 item 8) and the public ``lmpflow.load`` (item 7).

- The analysis cache (:func:`lmpflow.io.output.cached_json`) gives what the computation
  gives, of the same types, and on a hit computes nothing; other data, other arguments or no
  cache (``LMPFLOW_NO_CACHE``) compute afresh. The summary it caches is checked against an
  analytic jamming point: p = A (phi - phi_J) sampled on a loading branch.
- ``lmpflow.load`` takes a mapping and TOML text as it takes a file: the same scene as the
  shipped ``default`` from the same keys, ``base`` inheritance, overrides, and errors that
  name the key.
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pandas as pd
import pytest

import lmpflow
from lmpflow.io import output
from lmpflow.model.loading import builtin_configs
from lmpflow.post import summary

PHI_J, SLOPE = 0.640, 0.5


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(output.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(output.NO_CACHE_ENV, raising=False)


def _loading(n: int = 400, seed: int = 0) -> pd.DataFrame:
    """A loading branch through an analytic jamming point: p = SLOPE (phi - PHI_J) above it,
    with 1 % multiplicative noise; z* = 4 + 8 sqrt(p) above it, 0 below."""
    rng = np.random.default_rng(seed)
    phi = np.linspace(0.60, 0.66, n)
    p = SLOPE * np.clip(phi - PHI_J, 0, None) * (1 + 0.01 * rng.standard_normal(n))
    z = np.where(p > 0, 4 + 8 * np.sqrt(p), 0.0)
    return pd.DataFrame({"step": np.arange(n) * 100, "stage": 0, "branch": 0, "phi": phi,
                         "p": p, "ek_ep": np.full(n, 1e-7), "z": z, "z_star": z})


def test_a_cached_summary_is_the_computed_one_and_a_hit_computes_nothing(monkeypatch):
    df = _loading()
    fresh = summary.summarize(df, ["compress"], p_z=0.01)
    first = summary.summarize_cached(df, ["compress"], p_z=0.01)
    assert first == json.loads(json.dumps(fresh))  # the same numbers, as JSON types
    est = first["estimators"]["phi_J_p0"]
    assert abs(est["value"] - PHI_J) < max(3 * est["err"], 1e-3), est  # the analytic phi_J
    assert len(list((output.cache_folder()).glob("summary-*.json"))) == 1

    def refuse(*a, **k):
        raise AssertionError("a cache hit must not refit")

    monkeypatch.setattr(summary, "summarize", refuse)
    assert summary.summarize_cached(df, ["compress"], p_z=0.01) == first


def test_other_data_arguments_or_no_cache_compute_afresh(monkeypatch):
    df = _loading()
    summary.summarize_cached(df, ["compress"], p_z=0.01)
    calls = []
    real = summary.summarize

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(summary, "summarize", counting)
    moved = df.copy()
    moved.loc[len(df) - 1, "p"] *= 1.0001  # one sample differs
    summary.summarize_cached(moved, ["compress"], p_z=0.01)
    summary.summarize_cached(df, ["compress"], p_z=0.02)  # another argument
    assert len(calls) == 2
    monkeypatch.setenv(output.NO_CACHE_ENV, "1")
    assert output.cache_folder() is None
    summary.summarize_cached(df, ["compress"], p_z=0.01)
    assert len(calls) == 3


def test_fingerprint_sees_values_columns_and_dtypes():
    df = _loading(20)
    key = output.fingerprint(df, {"a": 1})
    assert key == output.fingerprint(df.copy(), {"a": 1})
    assert key != output.fingerprint(df.rename(columns={"z": "zz"}), {"a": 1})
    assert key != output.fingerprint(df.astype({"stage": "int32"}), {"a": 1})
    assert key != output.fingerprint(df, {"a": 2})
    changed = df.copy()
    changed.loc[3, "phi"] = np.nextafter(changed.loc[3, "phi"], 1)
    assert key != output.fingerprint(changed, {"a": 1})


def test_a_damaged_cache_entry_is_recomputed():
    calls = []

    def compute():
        calls.append(1)
        return {"x": 1.5, "y": [1, None]}

    assert output.cached_json("t", "k", compute) == {"x": 1.5, "y": [1, None]}
    (output.cache_folder() / "t-k.json").write_text("{not json")
    assert output.cached_json("t", "k", compute) == {"x": 1.5, "y": [1, None]}
    assert len(calls) == 2


def test_load_takes_a_mapping_or_toml_text_as_it_takes_the_file():
    path = builtin_configs()["default"]
    raw = tomllib.loads(path.read_text())
    want = lmpflow.load("default").model_dump()
    assert lmpflow.load(raw).model_dump() == want
    assert lmpflow.load(path.read_text()).model_dump() == want
    assert raw == tomllib.loads(path.read_text())  # the caller's mapping is not changed


def test_load_of_a_mapping_inherits_and_takes_overrides():
    scene = lmpflow.load({"base": "default", "name": "soft", "material": {"mu": 0.3},
                          "stages": [{"name": "unload", "remove": True}]},
                         ["particles.n=200"])
    default = lmpflow.load("default")
    assert scene.name == "soft" and scene.material.mu == 0.3 and scene.particles.n == 200
    assert scene.material.kn == default.material.kn
    assert [s.name for s in scene.stages] == [s.name for s in default.stages
                                              if s.name != "unload"]


@pytest.mark.parametrize("config, words", [
    ({"base": "default", "material": {"mu": -1}}, ["material.mu", "-1"]),
    ({"base": "no-such-scene"}, ["no-such-scene"]),
    ("base = 'default'\n[material\nmu = 1", ["config text", "TOML"]),
    (3, ["int", "mapping"]),
    ({"base": 3}, ["base = 3", "default", "chapter", "path"]),
])
def test_load_errors_name_what_is_wrong(config, words):
    with pytest.raises(lmpflow.ConfigError) as err:
        lmpflow.load(config)
    for w in words:
        assert w in str(err.value)


def test_the_cache_key_sees_an_edit_anywhere_in_the_package(tmp_path):
    """The code digest covers every module of the package, not only ``post``: an edit to
    the rattler rule (``model``) or to the contact statistics (``contacts``) keys a cached
    summary afresh (a reviewer's stale-cache case), and an unedited copy keys the same."""
    import shutil
    from pathlib import Path

    src = Path(lmpflow.__file__).parent
    copy = tmp_path / "lmpflow"
    shutil.copytree(src, copy, ignore=shutil.ignore_patterns("__pycache__", "*.so", "*.h",
                                                              "*.cpp"))
    base = output.code_version(copy)
    assert output.code_version(copy) == base
    for module in ("model/config.py", "contacts/stats.py", "post/jamming.py"):
        edited = tmp_path / module.replace("/", "_")
        shutil.copytree(copy, edited)
        (edited / module).write_text((edited / module).read_text() + "\n# an edit\n")
        assert output.code_version(edited) != base, module


def test_a_temporary_file_left_by_a_killed_writer_is_pruned(monkeypatch):
    import os
    import time

    folder = output.cache_folder()
    folder.mkdir(parents=True)
    old, new = folder / "summary-a.json.1.2.tmp", folder / "summary-b.json.1.3.tmp"
    for p in (old, new):
        p.write_text("{")
    os.utime(old, (time.time() - 2 * output.TMP_AGE,) * 2)
    output.cached_json("t", "k", lambda: {"x": 1})
    assert not old.exists() and new.exists()


def test_a_cached_file_is_made_once_per_key_and_copied_after(tmp_path, monkeypatch):
    made = []

    def make(path):
        made.append(path)
        path.write_text(f"drawn {len(made)}")
        return path

    a, b = tmp_path / "a" / "fig.png", tmp_path / "b" / "fig.png"
    a.parent.mkdir(), b.parent.mkdir()
    assert output.cached_file("figure", "k1", a, make).read_text() == "drawn 1"
    assert output.cached_file("figure", "k1", b, make).read_text() == "drawn 1"  # a copy
    assert made == [a]
    assert output.cached_file("figure", "k2", b, make).read_text() == "drawn 2"  # other key
    monkeypatch.setattr(output, "CACHE_FIGURES", 2)
    output.cached_file("figure", "k3", b, make)  # a third figure: the oldest one goes
    assert len(list(output.cache_folder().glob("figure-*.png"))) == 2
    monkeypatch.setenv(output.NO_CACHE_ENV, "1")
    assert output.cached_file("figure", "k1", b, make).read_text() == "drawn 4"
    assert made == [a, b, b, b]


def test_the_report_figure_key_sees_a_change_in_what_is_drawn(tmp_path):
    """One number of one run's tables changes the key; the same analyses give the same."""
    from dataclasses import replace

    from lmpflow.figures.chapter import figure_key
    from lmpflow.model import config
    from lmpflow.post.transitions import Transitions

    scene = config.load("default")
    tr = Transitions(np.ones(3), 0.1, 10.0, pd.DataFrame({"p_peak": [0.023]}))
    from lmpflow.post.analysis import RunAnalysis

    a = RunAnalysis(tmp_path, scene, {"mu": 0.1}, _loading(), _loading(50), tr,
                    pd.DataFrame({"z": [4.0]}), {"phi_J": 0.64})
    key = figure_key("fig12_1", [a])
    assert figure_key("fig12_1", [a]) == key and figure_key("fig12_2", [a]) != key
    other = a.loading.copy()
    other.loc[3, "p"] += 1e-12
    assert figure_key("fig12_1", [replace(a, loading=other)]) != key
    assert figure_key("fig12_1", [replace(a, summary={"phi_J": 0.65})]) != key
