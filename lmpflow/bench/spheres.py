"""A few spheres in a periodic box with the decks' own contact model, for analytic checks.

The model block is the one every deck issues (:func:`lmpflow.deck.render.model_context` of a
scene with the given material, rendered from ``model.lmp.j2``): the two-particle tests of the
contact law (``tests/test_contact.py``) and the cross-engine check against MercuryDPM
(``analysis/mercury/two_particle.py``) place the spheres and run LAMMPS themselves.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from lmpflow.deck.render import model_context
from lmpflow.deck.templates import render
from lmpflow.model.config import Material, Scene
from lmpflow.simulate import session
from lmpflow.simulate.inputs import resolve

BOX = 10.0
"""Half the edge of the periodic box: ``[-BOX, BOX]`` on each axis."""


def scene_with(pair: str = "auto", **material: float) -> Scene:
    """A one-stage scene of ``material`` evaluated by ``pair`` (``integration.pair``)."""
    return Scene.model_validate({"material": material, "integration": {"pair": pair},
                                 "stages": [{"type": "generate"}]})


def spheres(radii: Sequence[float], positions: Sequence[Sequence[float]],
            velocities: Sequence[Sequence[float]] | None = None,
            omegas: Sequence[Sequence[float]] | None = None, *, dt: float | None = None,
            pair: str = "auto", **material: float) -> tuple[Any, Material]:
    """A periodic box with the given spheres and the lmpflow contact model (no run yet),
    evaluated by ``pair`` (``integration.pair``); returns the LAMMPS instance and the
    material."""
    scene = scene_with(pair, **material)
    ctx = model_context(scene, replace(resolve(scene), vsolid=1.0))
    if dt is not None:
        ctx["dt"] = dt
    lmp = session.open_lammps()
    lmp.commands_string(f"""
units lj
atom_style sphere
atom_modify map array
newton {ctx["newton_pair"]} off
boundary p p p
region box block -{BOX} {BOX} -{BOX} {BOX} -{BOX} {BOX}
create_box 1 box
""")
    for k, (r, x) in enumerate(zip(radii, positions), 1):
        lmp.command(f"create_atoms 1 single {x[0]!r} {x[1]!r} {x[2]!r} units box")
        lmp.command(f"set atom {k} diameter {2 * r!r}")
    lmp.command(f"set atom * density {scene.material.density!r}")
    lmp.commands_string(render("model.lmp.j2", **ctx))
    for k, v in enumerate(velocities or [], 1):
        lmp.command(f"set atom {k} vx {v[0]!r} vy {v[1]!r} vz {v[2]!r}")
    for k, w in enumerate(omegas or [], 1):
        lmp.command(f"set atom {k} omega {w[0]!r} {w[1]!r} {w[2]!r}")
    return lmp, scene.material
