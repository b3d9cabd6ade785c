"""Dense frictional packings run by either contact engine, for the plugin-against-granular tests.

* :func:`gas_compression`: 300 spheres (radii 0.5-1.5) squeezed by ``fix deform`` from a gas at
  phi ~ 0.2 (collisions, contacts made and broken).
* :func:`jammed_compression`: a jammed packing (``jammed_data``, phi ~ 0.67, no springs) compressed
  further at a true strain rate of 2e-3 per time unit with a small neighbour skin (sliding contacts,
  frequent re-neighbouring, springs carried across rebuilds), optionally interrupted by
  write_restart / clear / read_restart with the model re-issued.

Also a script for ``mpiexec``: ``python packing_case.py ENGINE DATA OUT.npz [--newton off]``.
Per-atom states are returned sorted by atom id, with the contact pressure and the number of
neighbour-list builds.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lmpflow.contacts.stats import network_stats  # noqa: E402
from lmpflow.model.config import Material  # noqa: E402
from lmpflow.simulate import (  # noqa: E402
    plugin,
    session,
)
from lmpflow.simulate.observe import (  # noqa: E402
    NETWORK_COMPUTE,
    gather_contacts,
    local_contacts,
    network_vector,
)

FIELDS = ("x", "v", "f", "omega", "torque")
KN, ETA_N, KT, XT, MU = 1000.0, 5.0, 800.0, 0.5, 0.5
STEPS = 2000
MATERIAL = Material(kn=KN, gamma_n=ETA_N, kt_over_kn=KT / KN, gammat_over_gamman=XT, mu=MU)


ENGINES = ("granular", "lmpflow", "images", "positions")
"""pair granular; the lmpflow/hooke plugin; its images mode (ghosts that image owned spheres
read from them, newton off for pairs) with ghost velocities sent by LAMMPS; the images mode as
lmpflow runs it: LAMMPS sends ghosts positions only (comm_modify vel no), the plugin sends the
velocities of spheres owned by other processes itself."""


def model(engine: str, mu: float = MU) -> str:
    if engine == "granular":
        return ("pair_style granular\npair_coeff * * hooke "
                f"{KN} {ETA_N} tangential linear_history {KT} {XT} {mu} damping velocity\n")
    style = "lmpflow/hooke images" if engine in ("images", "positions") else "lmpflow/hooke"
    return (f"plugin load {plugin.path()}\npair_style {style}\n"
            f"pair_coeff * * {KN} {ETA_N} {KT} {XT} {mu}\n")


def newton_setting(engine: str, newton: str) -> str:
    """The ``newton`` command's value before the box: ``newton`` (pair and bond alike), or off
    for the images mode (bonds too: newton on for bonds would sum ghost forces back)."""
    return "off" if engine in ("images", "positions") else newton


def communication(engine: str) -> str:
    """Ghost velocities sent by LAMMPS, or not (positions: the plugin sends them); images mode has
    newton off for pairs (its setup makes the box with ``newton off off``, see
    :func:`newton_setting`)."""
    newton = "newton off\n" if engine in ("images", "positions") else ""
    return newton + f"comm_modify vel {'no' if engine == 'positions' else 'yes'}\n"


CONTACT_COMPUTES = {
    "granular": "compute lf_cpa all property/local patom1 patom2 cutoff radius\n"
                "compute lf_cpl all pair/local dist force p1 p2 p3 p10 p11 p12 cutoff radius\n",
    "lmpflow": "compute lf_cpp all pair/local force p4 p13 p14 p15 p16 p17 cutoff radius\n"
               f"compute {NETWORK_COMPUTE} all lmpflow/network 2\n",
}
CONTACT_COMPUTES["positions"] = CONTACT_COMPUTES["images"] = CONTACT_COMPUTES["lmpflow"]
"""The per-contact computes of lmpflow's model block for each engine (observe.local_contacts)."""


def dynamics(engine: str, skin: float = 0.2, mu: float = MU) -> str:
    """Model, integrator, damping and the computes lmpflow's model block defines."""
    return f"""{communication(engine)}{model(engine, mu)}neighbor {skin} bin
neigh_modify delay 0 every 1 check yes
timestep 0.002
fix nve all nve/sphere
fix visc all viscous 0.1
compute pr all pressure NULL virial
thermo_style custom step c_pr
thermo 100000
{CONTACT_COMPUTES[engine]}"""


def setup_gas(lmp, engine: str, newton: str = "on", mu: float = MU, n: int = 300,
              side: float = 20.0, seed: int = 4821, overlap: float = 1.0,
              diameters: tuple[float, float, int] = (1.0, 2.0, 99), then: str = "") -> None:
    """``n`` random spheres in a periodic cube of ``side``, diameters d0 + span * U(0, 1)
    (``diameters`` = (d0, span, seed)), ``then`` commands after the diameters are set."""
    d0, span, dseed = diameters
    lmp.commands_string(f"""units lj
atom_style sphere
atom_modify map array
newton {newton_setting(engine, newton)}
boundary p p p
region box block 0 {side} 0 {side} 0 {side}
create_box 1 box
create_atoms 1 random {n} {seed} NULL overlap {overlap} maxtry 1000
variable d atom {d0}+{span}*random(0,1,{dseed})
set group all diameter v_d
{then}set group all density 1.9099
velocity all create 0.01 87 loop geom
{dynamics(engine, mu=mu)}""")


SQUEEZE = "fix def all deform 1 x final 0 13.3 y final 0 13.3 z final 0 13.3 remap x"
SLOW = "fix def all deform 1 x trate -2e-3 y trate -2e-3 z trate -2e-3 remap x"


def state(lmp) -> dict[str, np.ndarray]:
    n = lmp.get_natoms()
    ids = np.array(lmp.gather_atoms("id", 0, 1)).astype(int)
    order = np.argsort(ids)
    out = {k: np.array(lmp.gather_atoms(k, 1, 3)).reshape(n, 3)[order] for k in FIELDS}
    out["pressure"] = np.array(lmp.extract_compute("pr", 0, 0))  # global scalar, this step
    if lmp.has_id("compute", NETWORK_COMPUTE):  # collective, as gather_atoms
        out["network"] = np.array(list(network_vector(lmp).values()), dtype=float)
        # the reference: network_stats of compute pair/local's rows, gathered on rank 0
        c = gather_contacts(local_contacts(lmp, MATERIAL), session.comm())
        if c is not None:
            ref = network_stats(c, KN, int(lmp.get_natoms()), 2)
            out["network_reference"] = np.array(list(ref.values()), dtype=float)
    return out


def gas_compression(engine: str, steps: int) -> dict[str, np.ndarray]:
    lmp = session.open_lammps()
    setup_gas(lmp, engine)
    lmp.command(SQUEEZE)
    lmp.command(f"run {steps} start 0 stop 3000")
    out = state(lmp)
    lmp.close()
    return out


def jammed_data(path: Path) -> Path:
    """Squeeze the gas to phi ~ 0.67 and relax it; ``write_data`` keeps no springs."""
    lmp = session.open_lammps()
    setup_gas(lmp, "lmpflow")
    lmp.command(SQUEEZE)
    lmp.command("run 3000")
    lmp.command("unfix def")
    lmp.command("run 1000")
    lmp.command(f"write_data {path}")
    lmp.close()
    return path


def refused(commands: str, message: str) -> None:
    """``commands`` in an empty box with the plugin loaded fail with ``message``."""
    import pytest

    lmp = session.open_lammps()
    lmp.commands_string("units lj\natom_style sphere\nregion b block 0 5 0 5 0 5\n"
                        f"create_box 1 b\ncomm_modify vel yes\nplugin load {plugin.path()}")
    with pytest.raises(Exception, match=message):
        lmp.commands_string(commands)
    lmp.close()


def small_box_data(path: Path) -> Path:
    """7 spheres squeezed into a periodic box of side 4.4, less than two cutoffs: sphere 1
    (diameter 4.5) touches its own periodic images, the others (diameters 1-2) meet it and
    each other through two faces at once."""
    lmp = session.open_lammps()
    setup_gas(lmp, "granular", n=7, side=9, seed=771, overlap=2.3, diameters=(1.0, 1.0, 98),
              then="set atom 1 diameter 4.5\n")
    lmp.commands_string("fix def all deform 1 x final 0 4.4 y final 0 4.4 z final 0 4.4 "
                        f"remap x\nrun 3000\nwrite_data {path}")
    lmp.close()
    return path


def from_data(data: Path, engine: str, skin: float = 0.05, newton: str = "on",
              compress: bool = True, read: str = "read_data", processors: str = "") -> str:
    """Commands that read ``data`` (``read_data``, or ``read_restart`` of a restart file) and set
    up the dynamics; with ``compress``, the slow compression too; ``processors``: LAMMPS's
    processor grid ("2 1 1"; LAMMPS's choice if empty)."""
    grid = f"processors {processors}\n" if processors else ""
    return (f"units lj\natom_style sphere\natom_modify map array\n"
            f"newton {newton_setting(engine, newton)}\n{grid}"
            f"{read} {data}\n{dynamics(engine, skin=skin)}{SLOW if compress else ''}")


def after_run(data: Path, engine: str, steps: int = 500, refresh: bool = True):
    """A LAMMPS instance (the caller closes it) after ``steps`` of the slow compression from
    ``data``; with ``refresh``, a ``run 0`` then sends the ghosts the step's end (positions
    after fix deform's remap, full-step velocities)."""
    lmp = session.open_lammps()
    lmp.commands_string(from_data(data, engine))
    lmp.command(f"run {steps}")
    if refresh:
        lmp.command("run 0 post no")
    return lmp


def jammed_compression(engine: str, data: Path, newton: str = "on", restart_at: int | None = None,
                       folder: Path | None = None, log: Path | None = None,
                       processors: str = "") -> dict[str, np.ndarray]:
    """STEPS steps of compression from ``data`` (skin 0.05: re-neighbouring every few steps)."""
    lmp = session.open_lammps(log)
    lmp.commands_string(from_data(data, engine, newton=newton, processors=processors))
    if restart_at is None:
        lmp.command(f"run {STEPS}")
    else:
        path = Path(folder or ".") / "case.restart"
        lmp.command(f"run {restart_at}")
        lmp.command(f"write_restart {path}")
        lmp.command("clear")
        lmp.commands_string(from_data(path, engine, newton=newton, read="read_restart",
                                      processors=processors))
        lmp.command(f"run {STEPS - restart_at}")
    out = state(lmp)
    lmp.close()
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    newton = args[args.index("--newton") + 1] if "--newton" in args else "on"
    grid = args[args.index("--processors") + 1] if "--processors" in args else ""
    got = jammed_compression(args[0], Path(args[1]), newton, processors=grid)
    if session.rank() == 0:
        np.savez(args[2], **got)
