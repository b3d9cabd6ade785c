"""How many steps a stage has left: the total and ETA of its progress bar.

A stage that ends at a step count (a compression at a fixed rate to ``until_phi``, a relax
without criteria) knows its length, and the bar shows it. One that ends on a condition does
not: the deck's step budget is an upper bound (an ``until_p`` stage's count to its
``max_phi`` / ``min_phi`` cap at its minimum rate: 6.8e7 steps for the ``unload`` of the
default scene at N = 50, which ends after 5.4e4). Such a stage's remaining steps are
estimated after every chunk from where it is and the rate in use:

* to a volume fraction ``phi_t`` (``until_phi``, at an adaptive rate): at the volumetric rate
  ``r`` in use the volume changes as ``V = V0 exp(-+r t)``, so ``|ln(phi_t / phi)| / (r dt)``
  steps;
* to a pressure ``p_t`` (``until_p``): the phi at which ``p = p_t`` on the straight line
  fitted through the stage's last :data:`HISTORY` samples of ``p(phi)``, then as above.
  Exact for a linear ``p(phi)`` at a fixed rate; where the adaptive rate falls with the
  pressure (``r ~ sqrt(p)``) it is low by up to 2x near the end, and it is refreshed every
  chunk. It is unknown (no total shown) until the stage has three samples, while the line's
  slope is within two standard errors of 0 (below jamming p stays ~0; rearrangements make
  it jump), where it heads away from ``p_t``, where it reaches ``p_t`` only past the cap
  or more than :data:`REACH` times the phi range of its samples away;
* a relax stage with criteria (kinetic energy, pressure, E_k/E_p): unknown.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from tqdm import tqdm

HISTORY = 6
"""Samples of a stage the pressure line is fitted through."""

REACH = 100.0
"""Farthest the line is extrapolated, in multiples of the phi range it was fitted over."""


@dataclass(frozen=True)
class Target:
    """Where a stage ends, as far as its remaining steps go."""

    exact: bool
    """The deck's step count is the stage's length (no condition ends it earlier)."""
    sign: int = -1
    """-1 compresses (phi grows), +1 decompresses."""
    dt: float = 1.0
    until_phi: float | None = None
    until_p: float | None = None
    cap_phi: float | None = None
    """The max_phi / min_phi of an ``until_p`` stage: it never goes past it."""


def target_of(stage: object, dt: float, adaptive: bool) -> Target:
    """The :class:`Target` of a scene's stage (a compress, decompress or relax model)."""
    kind = getattr(stage, "type", "")
    if kind in ("compress", "decompress"):
        until_phi = getattr(stage, "until_phi", None)
        until_p = getattr(stage, "until_p", None)
        cap = getattr(stage, "max_phi" if kind == "compress" else "min_phi", None)
        return Target(exact=until_phi is not None and not adaptive,
                      sign=-1 if kind == "compress" else 1, dt=dt, until_phi=until_phi,
                      until_p=until_p, cap_phi=cap)
    criteria = [getattr(stage, k, None) for k in ("until_ke", "until_p", "until_ek_ep")]
    return Target(exact=all(c is None for c in criteria), dt=dt)


def steps_to_phi(phi: float, phi_t: float, rate: float, dt: float) -> float:
    """Steps from ``phi`` to ``phi_t`` at the volumetric rate ``rate``: |ln(phi_t/phi)|/(r dt)."""
    return abs(math.log(phi_t / phi)) / (rate * dt)


class Remaining:
    """The steps a running stage has left (:meth:`steps`), from its samples
    (:meth:`observe`) and the rate in use; see the module doc."""

    def __init__(self, target: Target, history: int = HISTORY) -> None:
        self.target = target
        self.seen: deque[tuple[float, float]] = deque(maxlen=history)

    def observe(self, phi: float, p: float) -> None:
        """One sample of the stage (its phi and p)."""
        if math.isfinite(phi) and math.isfinite(p) and phi > 0:
            self.seen.append((phi, p))

    def steps(self, rate: float) -> float | None:
        """Steps left at ``rate`` (its absolute value), None where they cannot be known."""
        t = self.target
        if not self.seen or not rate:
            return None
        rate = abs(rate)
        phi = self.seen[-1][0]
        if t.until_phi is not None:
            return self._to(phi, t.until_phi, rate)
        if t.until_p is None or len(self.seen) < 3:
            return None
        phi_t = self._phi_at_p(t.until_p)
        if phi_t is None:
            return None
        if t.cap_phi is not None and -t.sign * (phi_t - t.cap_phi) > 0:
            return None  # past the cap: the fitted line says nothing reliable
        return self._to(phi, phi_t, rate)

    def _to(self, phi: float, phi_t: float, rate: float) -> float:
        """Steps to ``phi_t``, 0 where the stage is there or past it."""
        if -self.target.sign * (phi_t - phi) <= 0:
            return 0.0
        return steps_to_phi(phi, phi_t, rate, self.target.dt)

    def _phi_at_p(self, p_t: float) -> float | None:
        """The phi where the least-squares line p(phi) through the samples reaches ``p_t``;
        None where it does not head there in the stage's direction."""
        xs = [s[0] for s in self.seen]
        ys = [s[1] for s in self.seen]
        mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
        sxx = sum((x - mx) ** 2 for x in xs)
        if sxx <= 0:
            return None
        slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
        resid = sum((y - my - slope * (x - mx)) ** 2 for x, y in zip(xs, ys))
        if abs(slope) <= 2 * math.sqrt(resid / (len(xs) - 2) / sxx):  # not resolved
            return None
        phi, p = xs[-1], ys[-1]
        if (p >= p_t) if self.target.sign < 0 else (p <= p_t):  # there already
            return phi
        if slope == 0:
            return None
        dphi = (p_t - p) / slope
        if -self.target.sign * dphi <= 0:  # the line heads away from p_t
            return None
        if abs(dphi) > REACH * (max(xs) - min(xs)):  # too far beyond what it was fitted to
            return None
        return phi + dphi


class StageBar:
    """The progress bar of one run block: its total where the deck knows the stage's length,
    else the steps left estimated after every chunk (:class:`Remaining`), or none.

    Parameters
    ----------
    stage
        The scene's stage the block runs (None: a block of no stage, such as a resume's).
    name
        The bar's label.
    steps
        The block's step budget.
    dt
        The time step.
    adaptive
        Whether the block's rate is adaptive (then no rate-fixed length is known).
    show
        False: no bar (it still counts).
    """

    def __init__(self, stage: object | None, name: str, steps: int, dt: float,
                 adaptive: bool, show: bool) -> None:
        self.remain = None if stage is None else Remaining(target_of(stage, dt, adaptive))
        self.known = self.remain is None or self.remain.target.exact
        self.bar = tqdm(total=steps if self.known else None, desc=name, unit="step",
                        disable=not show, dynamic_ncols=True, leave=True)

    def chunk(self, row: dict[str, float], steps: int, done: bool,
              next_rate: Callable[[], float], rate: float | None = None) -> None:
        """A chunk of ``steps`` steps ended with the sample ``row`` (``done``: the block's
        last); ``next_rate()``: the rate of the next chunk, for the steps left; ``rate``: an
        adaptive rate in use, shown."""
        bar = self.bar
        if not self.known and self.remain is not None:  # the steps left at the next rate
            self.remain.observe(row["phi"], row["p"])
            more = None if done else self.remain.steps(next_rate())
            bar.total = (bar.n + steps if done else None if more is None
                         else bar.n + steps + math.ceil(more))
        bar.update(steps)
        bar.set_postfix(phi=f"{row['phi']:.4f}", p=f"{row['p']:.3g}",
                        ek_ep=f"{row['ek_ep']:.2e}", refresh=False,
                        **({"rate": f"{rate:.2g}"} if rate is not None else {}))

    def close(self) -> None:
        self.bar.close()
