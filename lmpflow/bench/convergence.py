"""The rate ladder (``lmpflow bench convergence``): jamming and p_z numbers against the rate.

The ladder runs the chapter's packing protocol at rates from 1e-3 down to 1e-6 (and the
accuracy front's cheaper variants), unloads each p_z packing to read phi_J and C_J where it
unjams, and extrapolates every Table 12.2 quantity to the chapter's rate, 1e-7. This module is
its public interface, for the CLI and the benches and scripts built on it
(:mod:`lmpflow.bench.accuracy`, ``analysis/unload_cj.py``): it defines nothing and gathers
the names of the modules that each hold one concept of the ladder, lowest first:

* :mod:`lmpflow.bench.ladder_protocol`: what a rung is (:class:`Rung`), its unloadings and
  the protocol setting each row measures (pure);
* :mod:`lmpflow.bench.ladder_plan`: the rungs of each phase as one sweep, phi_a from the
  scout runs or the recorded rows;
* :mod:`lmpflow.bench.ladder_series`: a rung's series from its run folders or its ``.npz``
  archive, and the archives' checksum manifest;
* :mod:`lmpflow.bench.ladder_rows`: a rung's row of ``ladder.csv`` (every estimator), cached
  by :data:`lmpflow.version.ESTIMATOR_VERSION`, merged into the recorded rows;
* :mod:`lmpflow.bench.ladder_unload`: running the unloadings, and the unloading-rate check
  (``unload_rate.csv``);
* :mod:`lmpflow.bench.ladder_stats`: seed means, the chapter-protocol estimates, the
  finite-size shift and the accuracy front (pure);
* :mod:`lmpflow.bench.ladder_report`: the BENCHMARKS.md section and ``ladder.png``.
"""

from __future__ import annotations

from lmpflow.bench.ladder_plan import (
    APPROACH_MARGIN,
    ONSET_P,
    SCOUT_RATE,
    approach_end,
    folders,
    phase_rungs,
    plan,
    plans,
    recorded,
    recorded_phi_a,
    scout_onsets,
    spec,
    unload_folder,
)
from lmpflow.bench.ladder_protocol import (
    CHAPTER_RATE,
    FIT_MAX_RATE,
    FRONT_SETTING,
    FRONT_UNLOAD_IMAX,
    HYBRID_P,
    HYBRID_SETTING,
    KEY,
    MUS,
    PHASES,
    SEEDS,
    SLOW_SETTING,
    SLOW_UNLOAD_MUS,
    SLOW_UNLOAD_RUNGS,
    UNLOAD_MAX_INERTIAL,
    UNLOAD_MAX_RATE,
    UNLOAD_MIN_RATE,
    UNLOAD_SLOW_IMAX,
    Rung,
    hybrid,
    rung_key,
    setting,
    unload_min_rate,
    unload_stage,
    unloads_of,
    with_defaults,
)
from lmpflow.bench.ladder_report import (
    PANELS,
    figure,
    finite_size_lines,
    markdown,
    slow_lines,
)
from lmpflow.bench.ladder_rows import (
    CHANGED,
    COST,
    ESTIMATORS,
    TABLE_C,
    estimator_version,
    ladder_table,
    least_cost,
    merge_rows,
    refresh,
    row_of,
    rung_row,
    usable,
)
from lmpflow.bench.ladder_series import (
    SERIES,
    RungSeries,
    archive_path,
    read_archive,
    read_rung,
    write_archive,
)
from lmpflow.bench.ladder_stats import (
    BASE_N,
    SHIFT_RATE,
    SLOW_QUANTITIES,
    TABLE_QUANTITIES,
    TOL_C,
    TOL_PHI,
    c_compared,
    chapter_estimates,
    chapter_estimates_at,
    extrapolate,
    extrapolate_ek_ep,
    finite_size_shift,
    headline,
    other_rule,
    seed_means,
)
from lmpflow.bench.ladder_unload import (
    merge_unload_rates,
    run_unloads,
    unload_rate_check,
    unload_rate_defaults,
    unload_rate_row,
    unload_scene,
    unloadable,
)
from lmpflow.model.physics import CHAPTER_DT as DT

__all__ = [
    "MUS", "SEEDS", "PHASES", "Rung", "KEY", "rung_key", "UNLOAD_MAX_INERTIAL", "UNLOAD_MIN_RATE",
    "UNLOAD_SLOW_IMAX", "SLOW_UNLOAD_MUS", "SLOW_UNLOAD_RUNGS", "SLOW_SETTING", "HYBRID_P",
    "unload_min_rate", "UNLOAD_MAX_RATE", "hybrid", "unload_stage", "FRONT_UNLOAD_IMAX",
    "unloads_of", "setting", "CHAPTER_RATE", "with_defaults", "FIT_MAX_RATE", "FRONT_SETTING",
    "HYBRID_SETTING", "DT", "APPROACH_MARGIN", "ONSET_P", "SCOUT_RATE", "phase_rungs", "spec",
    "approach_end", "scout_onsets", "folders", "recorded_phi_a", "recorded", "plan",
    "unload_folder", "plans", "unload_scene", "unloadable", "run_unloads", "unload_rate_row",
    "unload_rate_check", "unload_rate_defaults", "merge_unload_rates", "SERIES", "RungSeries",
    "read_rung", "archive_path", "write_archive", "read_archive", "ESTIMATORS", "CHANGED",
    "usable", "estimator_version", "rung_row", "row_of", "refresh", "ladder_table", "merge_rows",
    "COST", "least_cost", "TABLE_C", "seed_means", "extrapolate", "extrapolate_ek_ep",
    "SLOW_QUANTITIES", "TABLE_QUANTITIES", "chapter_estimates", "SHIFT_RATE", "BASE_N",
    "finite_size_shift", "chapter_estimates_at", "TOL_PHI", "headline", "c_compared", "other_rule",
    "TOL_C", "PANELS", "figure", "slow_lines", "finite_size_lines", "markdown",
]
