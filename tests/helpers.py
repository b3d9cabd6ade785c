"""Small LAMMPS systems for analytic tests, built with the same model block the decks use."""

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


ENGINES = ("lmpflow", "granular")
"""Both contact engines: the lmpflow/hooke plugin and LAMMPS pair granular."""


def scene_with(pair: str = "auto", **material: float) -> Scene:
    return Scene(material=Material(**material), integration={"pair": pair},
                 stages=[{"type": "generate"}])


def spheres(radii: Sequence[float], positions: Sequence[Sequence[float]],
            velocities: Sequence[Sequence[float]] | None = None,
            omegas: Sequence[Sequence[float]] | None = None, *, dt: float | None = None,
            pair: str = "auto", **material: float) -> tuple[Any, Material]:
    """A periodic box with the given spheres and the lmpflow contact model (no run yet),
    evaluated by ``pair`` (``integration.pair``)."""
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


def atom(lmp: Any, name: str, k: int):
    """Per-atom vector ``name`` of atom id ``k`` (serial)."""
    ids = list(lmp.numpy.extract_atom("id"))
    return lmp.numpy.extract_atom(name)[ids.index(k)].copy()
