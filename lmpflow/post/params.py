"""The parameters a run is named and grouped by, read from its scene: mu, the window's rate,
k_t/k_n, the viscosities, N and the seed (:func:`run_params`, :func:`run_name`), and which of
them tell a set of runs apart (:func:`differing`, :func:`disambiguate`: shared by Table 12.2's
plain names and the figures' TeX ones)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence

from lmpflow.model.config import Compress, Scene


def window_stage_indices(scene: Scene) -> list[int]:
    """Compression stages after the last restart stage (empty without a restart)."""
    st = scene.stages
    last = max((i for i, s in enumerate(st) if s.type == "restart"), default=None)
    if last is None:
        return []
    return [i for i, s in enumerate(st) if i > last and s.type == "compress"]


def run_params(scene: Scene) -> dict[str, float]:
    """The parameters the report groups and colours by (window rate: its first stage)."""
    m, st = scene.material, scene.stages
    idx = window_stage_indices(scene)
    rate = getattr(st[idx[0]], "strain_rate") if idx else next(
        (s.strain_rate for s in reversed(st) if isinstance(s, Compress)), float("nan"))
    return {"mu": float(m.mu), "strain_rate": float(rate), "kt_over_kn": float(m.kt_over_kn),
            "gamma_n": float(m.gamma_n), "gammat_over_gamman": float(m.gammat_over_gamman),
            "n": int(scene.particles.n)}


NAME_KEYS: tuple[tuple[str, str], ...] = (
    ("mu", "mu"), ("strain_rate", "rate"), ("kt_over_kn", "kt/kn"), ("gamma_n", "gamma_n"),
    ("gammat_over_gamman", "gt/gn"), ("n", "N"), ("seed", "seed"))
"""The parameters a run is named by (:func:`run_name`), as ``key=value``, in this order."""


def name_values(scene: Scene) -> dict[str, float]:
    """The values of :data:`NAME_KEYS` of a run of ``scene``."""
    return {**run_params(scene), "seed": int(scene.particles.seed)}


def run_name(values: dict[str, float], keys: list[str] | None = None) -> str:
    """A run named by its parameters: ``mu=0.1 rate=0.0003 seed=2`` (``keys`` of
    :data:`NAME_KEYS`; default all of them)."""
    keys = [k for k, _ in NAME_KEYS] if keys is None else keys
    short = dict(NAME_KEYS)
    return " ".join(f"{short[k]}={values[k]:g}" for k in keys if k in values)


def differing(values: Sequence[Mapping[str, float]], order: Sequence[str]) -> list[str]:
    """The keys of ``order`` (in its order) that every run has and whose values differ
    between these runs; ``["mu"]`` (the parameter a study varies first) when none does."""
    keys = [k for k in order
            if all(k in v for v in values) and len({float(v[k]) for v in values}) > 1]
    return keys or ["mu"]


def disambiguate(names: Sequence[str], labels: Sequence[str]) -> list[str]:
    """``names`` with ``(label)`` appended to those that more than one run shares."""
    counts = Counter(names)
    return [f"{n} ({label})" if counts[n] > 1 else n for n, label in zip(names, labels,
                                                                          strict=True)]
