"""The adaptive strain rate of a (de)compression block (``RunSpec.adaptive``).

With the plugin the rate lives inside LAMMPS: the deck's ``fix lf_deform all lmpflow/adapt``
(``Adaptive.in_lammps``; ``lmpflow/simulate/plugin/fix_lmpflow_adapt.h``) sets it at every
multiple of ``sample_every`` steps from the pressure, cuts the stage at its phi target and ends
it, all inside the run, so that the saved deck under plain ``lmp`` takes the same steps: the
driver only reads the fix (the rate of the last step for the series, whether the stage is
done). With pair granular (no plugin), the rate is chosen in Python between chunks: before every
chunk the rate is set from the last sample's pressure by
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

from lmpflow.deck.render import ADAPT_FIX, Adaptive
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
        self.in_lammps = ad.in_lammps
        """The deck's fix lmpflow/adapt sets the rate (the driver reads it)."""
        self.p = float(lmp.extract_variable("lf_p"))
        self.phi = float(lmp.extract_variable("lf_phi"))

    def rate_for(self, p: float) -> float:
        """The rate at pressure ``p``."""
        m = self.scene.material
        return physics.adaptive_rate(self.ad.inertial_bound(p), self.scene.particles.d,
                                     m.density, p, m.kn, self.ad.rate_min, self.ad.rate_max)

    def _fix(self, k: int) -> float:
        """Element ``k`` of fix lmpflow/adapt's vector: 0 the signed rate of the last step's
        box, 1 done, 2 the signed rate of the next step (each process holds them all)."""
        from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR

        return float(self.lmp.extract_fix(ADAPT_FIX, LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR, k))

    @property
    def signed(self) -> float:
        """The volumetric rate of the last chunk's end, signed as the series stores it (< 0
        decompressing)."""
        return self._fix(0) if self.in_lammps else -self.ad.sign * self.rate

    def begin_chunk(self, n: int) -> tuple[int, bool]:
        """Set the rate of a chunk of ``n`` steps from the last sample's pressure (collective).

        Returns
        -------
        n, changed
            The chunk's length, cut at the phi target (at least one step); whether fix deform
            was redefined (then a new run segment starts at the chunk's first step).
        """
        if self.in_lammps:  # the fix decides inside the run: the chunk stays as it is
            self.rate = abs(self._fix(2))
            return n, False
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
        """Whether the sample ``row`` is at or past the phi target (False without one); with
        the fix, whether the fix ended the stage (at its target or its stop condition)."""
        if self.in_lammps:
            return self._fix(1) > 0.5
        return self.ad.target_phi is not None and (
            -self.ad.sign * (row["phi"] - self.ad.target_phi) >= -1e-12)

    def follow(self, row: dict[str, float] | None) -> None:
        """Take the new sample's ``p`` and ``phi`` (rank 0's ``row``; collective)."""
        state = self.bcast({"p": row["p"], "phi": row["phi"]} if row else None)
        self.p, self.phi = state["p"], state["phi"]
