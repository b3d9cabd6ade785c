"""The adaptive strain rate of a (de)compression block (``RunSpec.adaptive``), chosen in Python
between chunks.

Before every chunk the rate is set from the last sample's pressure by
:func:`lmpflow.model.physics.adaptive_rate` (the inertial number bound of the stage, clamped
to ``[rate_min, rate_max]``); where it changed, ``fix deform`` is redefined, and the run
starts a new segment there (its origin is now). A chunk toward a volume-fraction target is
cut at the step that reaches it at that rate, and the block ends at the first sample at or past
the target. All the adaptive-rate control of the driver lives here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from lmpflow.deck.render import Adaptive
from lmpflow.model import physics
from lmpflow.model.config import Scene


class AdaptiveRate:
    """The rate of one adaptive block, and the last sample's ``p`` and ``phi`` it follows.

    Parameters
    ----------
    ad
        The block's adaptive-rate description.
    scene
        The scene (its material, particle diameter and time step).
    lmp
        The LAMMPS instance (collective: every rank holds one).
    bcast
        Broadcast from rank 0 (the identity on one process).
    rate
        The block's starting rate (its magnitude is used).
    """

    def __init__(self, ad: Adaptive, scene: Scene, lmp: Any, bcast: Callable[[Any], Any],
                 rate: float) -> None:
        self.ad, self.scene, self.lmp, self.bcast = ad, scene, lmp, bcast
        self.rate = abs(rate)
        """The magnitude of the rate in use."""
        self.p = float(lmp.extract_variable("lf_p"))
        self.phi = float(lmp.extract_variable("lf_phi"))

    def rate_for(self, p: float) -> float:
        """The rate at pressure ``p``."""
        m = self.scene.material
        return physics.adaptive_rate(self.ad.inertial_bound(p), self.scene.particles.d,
                                     m.density, p, m.kn, self.ad.rate_min, self.ad.rate_max)

    @property
    def signed(self) -> float:
        """The volumetric rate in use, signed as the series stores it (< 0 decompressing)."""
        return -self.ad.sign * self.rate

    def begin_chunk(self, n: int) -> tuple[int, bool]:
        """Set the rate of a chunk of ``n`` steps from the last sample's pressure (collective).

        Returns
        -------
        n, changed
            The chunk's length, cut at the phi target (at least one step); whether fix deform
            was redefined (then a new run segment starts at the chunk's first step).
        """
        new = self.bcast(self.rate_for(self.p))
        changed = new != self.rate
        if changed:
            self.lmp.command("unfix lf_deform")
            self.lmp.command(self.ad.deform_line(new))
            self.rate = new
        if self.ad.target_phi is not None:
            left = math.log(self.ad.target_phi / self.phi) * -self.ad.sign / (
                self.rate * self.scene.integration.dt)
            n = max(1, min(n, math.ceil(left - 1e-9)))
        return n, changed

    def reached(self, row: dict[str, float]) -> bool:
        """Whether the sample ``row`` is at or past the phi target (False without one)."""
        return self.ad.target_phi is not None and (
            -self.ad.sign * (row["phi"] - self.ad.target_phi) >= -1e-12)

    def follow(self, row: dict[str, float] | None) -> None:
        """Take the new sample's ``p`` and ``phi`` (rank 0's ``row``; collective)."""
        state = self.bcast({"p": row["p"], "phi": row["phi"]} if row else None)
        self.p, self.phi = state["p"], state["phi"]
