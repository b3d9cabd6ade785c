"""The rate ladder's protocol: what a rung is, and how its p_z packing is unloaded.

A rung (:class:`Rung`) is one run of the shipped ``ladder`` config: friction, the rate through
jamming, seed, size, the end of its approach and its time step; :meth:`Rung.overrides` are
its keys in the ladder's sweep (:mod:`lmpflow.bench.ladder_plan`). Its p_z packing gets the
unloadings of :func:`unloads_of` (the decompress stage of :func:`unload_stage`), and each
(rung, unloading) pair is measured under one protocol *setting* (:func:`setting`): the
ladder's, the slow unloading's (:data:`SLOW_SETTING`, C_J's reference) or one of the accuracy
front's cheaper variants (:data:`FRONT_SETTING`, :data:`HYBRID_SETTING`). A recorded row of
``ladder.csv`` is named by :data:`KEY`; :func:`with_defaults` gives the rows recorded before
the front their protocol columns. Pure definitions: no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lmpflow.model.physics import CHAPTER_DT as DT

MUS = (0.0, 1e-4, 0.1, 1.0)
SEEDS = (1, 2, 3)
PHASES = ("fast", "mid", "slow", "finite", "front", "front4096")


CHAPTER_RATE = 1e-7


FIT_MAX_RATE = 1e-4
"""Rungs at or below this rate enter the extrapolation (1e-3 is a dense flow: shown, not fitted)."""


@dataclass(frozen=True)
class Rung:
    """One run of the ladder: friction, rate through jamming, seed, size, approach end."""
    mu: float
    rate: float
    seed: int
    n: int = 1000
    phi_a: float = 0.51
    dt_factor: float = 1.0
    """Time step as a multiple of the chapter's (the accuracy front's cheaper settings)."""

    @property
    def approach_rate(self) -> float:
        return max(self.rate, 1e-4)

    @property
    def load_rate(self) -> float:
        return max(self.rate, 1e-5)

    @property
    def sample_every(self) -> int:
        """About 2e-5 of volumetric strain per sample through jamming, 10 to 1000 steps."""
        return int(min(1000, max(10, round(2e-5 / (self.rate * DT * self.dt_factor), -1))))

    def overrides(self) -> dict[str, Any]:
        out = {"material.mu": self.mu, "particles.seed": self.seed, "particles.n": self.n,
               "stages.approach.until_phi": self.phi_a,
               "stages.approach.strain_rate": self.approach_rate,
               "stages.jam.strain_rate": self.rate,
               "stages.load.strain_rate": self.load_rate,
               "output.sample_every": self.sample_every}
        if self.dt_factor != 1.0:  # the ladder's own rungs keep their keys (and hashes)
            out["integration.dt"] = DT * self.dt_factor
        return out


KEY = ("mu", "rate", "seed", "n", "setting")
"""Columns that name a row of ``ladder.csv`` (a rung under one protocol setting)."""


def rung_key(rung: Rung) -> tuple[float, float, int, int, float]:
    return (rung.mu, rung.rate, rung.seed, rung.n, rung.dt_factor)


def with_defaults(rows: "Any") -> "Any":
    """Rows recorded before the accuracy front have no ``setting``/``dt_factor``/
    ``unload_imax``: they are ladder rows at the chapter's dt, unloaded at
    UNLOAD_MAX_INERTIAL where they have an unloading."""
    out = rows.copy()
    if "dt_factor" not in out:
        out["dt_factor"] = 1.0
    if "unload_imax" not in out:
        unl = out["unload_cpu_seconds"].notna() if "unload_cpu_seconds" in out else False
        out["unload_imax"] = np.where(unl, UNLOAD_MAX_INERTIAL, np.nan)
    if "setting" not in out:
        out["setting"] = "ladder"
    out["dt_factor"] = out["dt_factor"].fillna(1.0).astype(float)
    out["setting"] = out["setting"].fillna("ladder")
    for c in ("mu", "rate"):
        out[c] = out[c].astype(float)
    for c in ("seed", "n"):
        out[c] = out[c].astype(int)
    return out


UNLOAD_MAX_INERTIAL = 3e-4
UNLOAD_MIN_RATE = 1e-6
UNLOAD_SLOW_IMAX = 3e-5
"""I_max of the slow unloading that checks C_J against the unloading's own rate (near p -> 0
the ladder's unloading at 3e-4 is dynamic: E_k/E_p ~ 1e-2 at p ~ 1e-4)."""


UNLOAD_MAX_RATE = 1e-4


FRONT_UNLOAD_IMAX = 1e-3
"""I_max of the accuracy front's unloadings (the rate ladder found phi_J unchanged to 1e-4
between 1e-4 and 1e-3)."""


SLOW_UNLOAD_MUS = (0.0, 1e-4, 0.1)
"""mu of the rungs that get the slow unloading (C_J's reference). At mu = 1 the packing
collapses from p ~ 1e-4 to 0 within a few samples even there: no C_J (seed 1, measured)."""
SLOW_UNLOAD_RUNGS = {1e-4: (1, 2, 3), 1e-5: (1, 2, 3), 1e-6: (1,)}
"""Loading rate -> seeds whose ladder rung (N = 1000, the chapter's dt) gets the slow
unloading: the loading-rate dependence of the quasi-static C_J (a rung whose run folder is
gone is not unloaded: the table's seed counts say what ran). The ladder has one seed at 1e-6
(mu = 0, 1e-4 unloaded; the mu = 0.1 rung is gone), so mu <= 1e-4 is extrapolated over three
loading rates and mu = 0.1 over two."""
SLOW_SETTING = f"ladder, unload I_v <= {UNLOAD_SLOW_IMAX:g}"
"""Label of the ladder's rows unloaded slowly (the reference of C_J)."""
HYBRID_P = 2e-3
"""The front's slow unloading is fast (I_v <= FRONT_UNLOAD_IMAX) down to this pressure and
slow (I_v <= UNLOAD_SLOW_IMAX) below it: z* at p <= 3e-4, which C_J reads, recovered the
fully slow unloading's (seed 1, mu = 0: 6.00 against 5.97 at p ~ 2e-5) in 44 % of its steps."""


FRONT_SETTING = "rate 0.0001, dt x2, unload I_v <= 0.001"
"""The accuracy front's fast protocol, run at both sizes with 3 seeds each."""
HYBRID_SETTING = (f"rate 0.0001, dt x2, unload I_v <= {FRONT_UNLOAD_IMAX:g}, "
                  f"{UNLOAD_SLOW_IMAX:g} below p = {HYBRID_P:g}")
"""The same loading with the hybrid unloading (:func:`hybrid`): C_J's cheap protocol."""


def unload_min_rate(max_inertial: float) -> float:
    """The rate floor of an unloading: 1e-6, or the chapter's 1e-7 for the slow one (whose
    bound on I_v would otherwise be capped by the floor near p -> 0)."""
    return CHAPTER_RATE if max_inertial <= UNLOAD_SLOW_IMAX else UNLOAD_MIN_RATE


def hybrid(dt_factor: float, max_inertial: float) -> bool:
    """Whether an unloading is the front's hybrid (:data:`HYBRID_P`): the slow one of a rung
    at a larger time step (the ladder's own rungs get the fully slow one)."""
    return dt_factor != 1.0 and max_inertial == UNLOAD_SLOW_IMAX


def unload_stage(max_inertial: float, dt_factor: float = 1.0) -> dict[str, Any]:
    """The decompress stage (``unload``) of an unloading at ``max_inertial``."""
    stage = {"type": "decompress", "name": "unload",
             "strain_rate": unload_min_rate(max_inertial), "max_inertial": max_inertial,
             "max_rate": UNLOAD_MAX_RATE, "until_p": 1e-7, "min_phi": 0.5}
    if hybrid(dt_factor, max_inertial):
        stage.update(max_inertial=FRONT_UNLOAD_IMAX, slow_below_p=HYBRID_P,
                     slow_max_inertial=max_inertial)
    return stage


def unloads_of(rung: Rung) -> tuple[float, ...]:
    """I_max of the unloadings a rung's p_z packing gets: the ladder's (the chapter's dt, rate
    at most FIT_MAX_RATE: 1e-3 is a dense flow, shown without one) and the accuracy front's
    (the 1e-3 rungs at N = 1000 and the larger-dt rungs)."""
    out = []
    if rung.dt_factor == 1.0 and rung.rate <= FIT_MAX_RATE:
        out.append(UNLOAD_MAX_INERTIAL)
    if rung.dt_factor != 1.0 or (rung.n == 1000 and rung.rate == 1e-3):
        out.append(FRONT_UNLOAD_IMAX)
    slow_ladder = (rung.dt_factor == 1.0 and rung.n == 1000 and rung.mu in SLOW_UNLOAD_MUS
                   and rung.seed in SLOW_UNLOAD_RUNGS.get(rung.rate, ()))
    if slow_ladder or rung.dt_factor != 1.0:
        out.append(UNLOAD_SLOW_IMAX)  # C_J's reference, or the front's hybrid
    return tuple(out)


def setting(rung: Rung, imax: float | None) -> str:
    """Label of the protocol a row measures: ``ladder`` (the chapter's dt; unloaded at
    UNLOAD_MAX_INERTIAL if at all) or the front's cheaper variant."""
    if rung.dt_factor == 1.0 and imax in (None, UNLOAD_MAX_INERTIAL):
        return "ladder"
    if rung.dt_factor == 1.0 and imax == UNLOAD_SLOW_IMAX:
        return SLOW_SETTING
    dt = "" if rung.dt_factor == 1.0 else f", dt x{rung.dt_factor:g}"
    if imax is not None and hybrid(rung.dt_factor, imax):
        return (f"rate {rung.rate:g}{dt}, unload I_v <= {FRONT_UNLOAD_IMAX:g}, "
                f"{imax:g} below p = {HYBRID_P:g}")
    return f"rate {rung.rate:g}{dt}, unload I_v <= {imax:g}"
