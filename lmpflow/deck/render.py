"""Render a scene into a LAMMPS deck: one block per stage, from the templates in ``inputs/``.

The deck text is exactly what the driver executes, except that the driver splits each block's
``run N`` into chunks (``run C start S0 stop S0+N``), which LAMMPS treats as one run (fix deform
keeps its origin). The text alone runs unchanged under the plain ``lmp`` executable from the run
folder. Rendering touches no files: what it needs from outside the scene (engine, plugin path,
volumes, the names of the run folder's files) comes in as :class:`Inputs` (found by
:func:`lmpflow.simulate.inputs.resolve`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from lmpflow.deck.templates import number, render
from lmpflow.errors import ConfigError
from lmpflow.model.config import Checkpoint, Compress, Decompress, Generate, Relax, Restart, Scene
from lmpflow.model.physics import inertial_bound
from lmpflow.version import __version__

ENGINES = {"lmpflow/hooke": "lmpflow", "granular": "granular"}
"""pair style -> ``integration.pair`` value."""
PAIR_STYLES = {v: k for k, v in ENGINES.items()}
"""``integration.pair`` value -> pair style."""


@dataclass(frozen=True)
class Files:
    """The run folder's files a deck names, relative to the folder it runs in (named by
    :mod:`lmpflow.io.folder`, passed in by :func:`lmpflow.simulate.inputs.resolve`)."""

    data: str
    """The data file the generate block writes (``write_data``)."""
    dump: str
    """The dump of ``output.dump_every``."""
    checkpoints: Mapping[str, str]
    """The restart file of each checkpoint stage, by stage name (what a ``restart`` stage with
    ``checkpoint = NAME`` reads)."""
    plugin: str | None = None
    """The copy of the plugin beside the deck, which the deck then loads (a run folder's: see
    :func:`beside`); None: the deck loads :attr:`Inputs.plugin` where it is."""


@dataclass(frozen=True)
class Inputs:
    """The resolved outside world of one deck.

    Attributes
    ----------
    engine : ``"lmpflow"`` (the plugin) or ``"granular"`` (LAMMPS pair granular).
    plugin : path of the plugin the deck loads (``plugin load PATH``); None for granular.
    vsolid : solid volume sum(4/3 pi r^3) of the packing.
    v0 : volume at the protocol's origin (strain_v = ln(V0/V)).
    ranks : MPI processes the deck runs on: on more than one, the deck sets LAMMPS's
        processor grid (:func:`processor_grid`).
    files : the run folder's files the deck names (keyword only).
    """

    engine: str
    plugin: str | None
    vsolid: float
    v0: float
    ranks: int = 1
    files: Files = field(kw_only=True)

    def __post_init__(self) -> None:
        if self.engine not in PAIR_STYLES:
            raise ValueError(f"engine = {self.engine!r}: allowed {sorted(PAIR_STYLES)}")
        if (self.plugin is None) != (self.engine == "granular"):
            raise ValueError(f"engine {self.engine!r} with plugin = {self.plugin!r}: the plugin "
                             "engine needs its path, pair granular none")
        if not (isinstance(self.ranks, int) and self.ranks >= 1):
            raise ValueError(f"ranks = {self.ranks!r}: allowed an integer >= 1")


def beside(inputs: Inputs, plugin: str) -> Inputs:
    """``inputs`` for a deck that loads the plugin from its copy ``plugin`` beside it (a name
    relative to the deck's folder), as a run folder holds it: the folder then runs under plain
    ``lmp`` from anywhere (:mod:`lmpflow.deck.folder` writes the copy). Unchanged for pair
    granular."""
    if inputs.plugin is None:
        return inputs
    return replace(inputs, files=replace(inputs.files, plugin=plugin))


def deform_line(rate: float) -> str:
    """``fix deform`` of the compress and decompress templates at the signed true volumetric
    ``rate`` (> 0 expands): each axis at rate/3, V = V0 exp(rate t), velocities left alone
    (``remap x``: they are the non-affine ones)."""
    r = repr(rate / 3.0)
    return (f"fix             lf_deform all deform 1 x trate {r} y trate {r} z trate {r} "
            "remap x units box")


ADAPT_FIX = "lf_deform"
"""The ID of a (de)compression's box fix: ``fix deform``, or the plugin's ``lmpflow/adapt``."""


@dataclass(frozen=True)
class Adaptive:
    """A rate adapted to the pressure (:func:`lmpflow.model.physics.adaptive_rate`): inside
    LAMMPS by the plugin's ``fix lmpflow/adapt`` (``in_lammps``; :func:`adapt_line`), else,
    with pair granular, chosen by the driver between chunks."""

    max_inertial: float
    rate_min: float
    rate_max: float
    sign: int
    """-1 compresses (V = V0 exp(-rate t)), +1 decompresses."""
    target_phi: float | None
    """until_phi of the stage, else its max_phi / min_phi cap: the driver ends the last chunk
    on it (the step budget, counted at the minimum rate, would overshoot the cap)."""
    slow_below_p: float | None = None
    slow_max_inertial: float | None = None
    in_lammps: bool = False
    """The deck's ``fix lf_deform all lmpflow/adapt`` sets the rate (the plugin is loaded):
    the driver only reads it (:mod:`lmpflow.simulate.adaptive`)."""

    def inertial_bound(self, p: float) -> float:
        """The I_v bound at pressure ``p``: ``slow_max_inertial`` below ``slow_below_p``."""
        return inertial_bound(p, self.max_inertial, self.slow_below_p, self.slow_max_inertial)

    def deform_line(self, rate: float) -> str:
        """The ``fix deform`` the template issues, at ``rate``."""
        return deform_line(self.sign * rate)


def adapt_line(ad: Adaptive, every: int, d: float, density: float, kn: float,
               stop: str | None) -> str:
    """The plugin's ``fix lmpflow/adapt`` for ``ad``: the rate of
    :func:`lmpflow.model.physics.adaptive_rate` from ``v_lf_p`` at every multiple of ``every``
    steps (``d``, ``density``, ``kn``: the scene's), the stage ending at ``ad.target_phi`` or
    where the variable ``stop`` is > 0.5 (see ``lmpflow/simulate/plugin/fix_lmpflow_adapt.h``)."""
    num = number
    words = [f"fix             {ADAPT_FIX} all lmpflow/adapt {every}",
             "compress" if ad.sign < 0 else "expand", f"rate {num(ad.rate_min)} {num(ad.rate_max)}",
             f"inertial {num(ad.max_inertial)}", f"d {num(d)} density {num(density)} kn {num(kn)}",
             "pressure lf_p phi lf_phi"]
    if ad.slow_below_p is not None and ad.slow_max_inertial is not None:
        words.append(f"slow {num(ad.slow_below_p)} {num(ad.slow_max_inertial)}")
    if ad.target_phi is not None:
        words.append(f"target {num(ad.target_phi)}")
    if stop is not None:
        words.append(f"stop {stop}")
    return " ".join(words)


@dataclass(frozen=True)
class RunSpec:
    """How a block's ``run`` is evaluated."""

    steps: str
    """An integer literal, or the name of a LAMMPS variable holding the step count."""
    stop_variable: str | None = None
    """Equal-style variable that is > 0.5 when the stage is done (also used by ``fix halt``)."""
    until_ek_ep: float | None = None
    """Python-side criterion checked on each sample."""
    strain_rate: float = 0.0
    """Signed volumetric rate (< 0 while decompressing), stored with each sample."""
    line: str = ""
    """The deck's own ``run`` line, which the driver replaces by chunks."""
    adaptive: Adaptive | None = None
    check_every: int = 1
    """Steps between ``fix halt``'s checks of ``stop_variable``."""


@dataclass(frozen=True)
class Block:
    """One stage of the deck: commands, an optional run, commands after it."""

    stage: str
    kind: str
    before: str
    run: RunSpec | None = None
    after: str = ""
    checkpoint: str | None = None
    """Relative path of a restart file this block writes."""
    reads: str | None = None
    """Path of the restart file this block reads (verified before LAMMPS reads it)."""


@dataclass(frozen=True)
class Deck:
    blocks: list[Block]
    vsolid: float
    v0: float
    """Volume at the protocol's origin (strain_v = ln(V0/V))."""
    engine: str
    """``lmpflow`` (the plugin) or ``granular``: the ``integration.pair`` it was rendered for."""
    start_index: int = 0
    """Index in ``scene.stages`` of the first rendered block's stage."""
    steps_done: int = 0
    """Steps of that stage already run before a resume."""

    @property
    def text(self) -> str:
        parts = []
        for b in self.blocks:
            parts.append(b.before.rstrip("\n"))
            if b.run is not None:
                parts.append(b.run.line.rstrip("\n"))
            if b.after.strip():
                parts.append(b.after.rstrip("\n"))
        return "\n".join(parts) + "\n"


def model_context(scene: Scene, inputs: Inputs) -> dict:
    """The template variables of the model block (contact law, damping, output cadence)."""
    m, p = scene.material, scene.particles
    images = images_mode(scene, inputs)
    if m.contact_lever != "radius" and inputs.plugin is None:
        raise ConfigError(f"material.contact_lever = {m.contact_lever!r}: only the lmpflow/hooke "
                          "plugin offers it, and this scene runs with pair granular (integration"
                          f".pair = {scene.integration.pair!r}: no plugin built here, or a restart "
                          "written by pair granular); allowed: contact_lever = 'radius', or "
                          "integration.pair = 'lmpflow'")
    return dict(
        version=__version__, scene_name=scene.name,
        # LAMMPS's newton for pairs: on for Newton's third law, but off in the images mode,
        # which keeps it itself
        newton_pair="on" if scene.integration.newton and not images else "off",
        kn=m.kn, kt=m.kt, gamma_n=m.gamma_n, x_gamma_t=m.gammat_over_gamman, mu=m.mu,
        frictional=m.mu > 0, gamma_b=m.gamma_b, gamma_br=m.gamma_br, skin=scene.integration.skin,
        dt=scene.integration.dt, d=p.d, density=m.density, vsolid=inputs.vsolid,
        sample_every=scene.output.sample_every, data_file=inputs.files.data,
        dump_every=scene.output.dump_every, dump_file=inputs.files.dump,
        pair_plugin=(f"./{inputs.files.plugin}" if inputs.plugin and inputs.files.plugin
                     else inputs.plugin),
        plugin_built=inputs.plugin,
        images=images, ghost_velocity=not images, processors=processor_grid(inputs.ranks),
        min_contacts=scene.rattler_min_contacts, contact_lever=m.contact_lever,
    )


def restart_block(scene: Scene, inputs: Inputs, name: str, path: str, **model: Any) -> str:
    """The text of a block that continues ``scene`` from the restart file ``path`` (as a
    ``restart`` stage named ``name`` does), with variables of the model commands changed
    (``model``: keys of :func:`model_context`, such as ``dt``, ``kt``, ``mu``, ``gamma_n``,
    ``x_gamma_t``, ``gamma_b``, ``gamma_br``; ``frictional`` follows ``mu``).

    For stress tests of a contact law outside a scene's ranges (sticking friction at mu = 1e3,
    a background damping without gamma_n: :mod:`lmpflow.bench.stability`). Unchanged, it is
    the block :func:`render_deck` renders for such a stage."""
    ctx = model_context(scene, inputs)
    unknown = sorted(set(model) - set(ctx))
    if unknown:
        raise ValueError(f"model variables {unknown}: unknown; allowed: {sorted(ctx)}")
    ctx.update(model)
    ctx["frictional"] = ctx["mu"] > 0
    return render("restart.lmp.j2", name=name, path=path, **ctx)


def processor_grid(ranks: int) -> tuple[int, int, int] | None:
    """LAMMPS's processor grid (``processors PX PY PZ``) for ``ranks`` processes on lmpflow's
    periodic cube: the grid of least subdomain surface, as LAMMPS chooses it (for a cube of side
    L, L^2 (PX + PY + PZ) / P), with the split dimensions first (PX >= PY >= PZ). LAMMPS sends
    ghosts dimension by dimension, x first, and each later swap forwards the ghosts of the
    earlier ones: with the splits first, the messages between processes carry the fewest
    ghosts (owned spheres only, on two), and the copies within a process come last. None on
    one process (no command)."""
    if ranks == 1:
        return None
    grids = [(px, py, ranks // (px * py)) for px in range(1, ranks + 1) if ranks % px == 0
             for py in range(1, ranks // px + 1) if (ranks // px) % py == 0]
    px, py, pz = sorted(min(grids, key=sum), reverse=True)
    return px, py, pz


def images_mode(scene: Scene, inputs: Inputs) -> bool:
    """Whether the deck uses the plugin's images mode (``pair_style lmpflow/hooke images``):
    the plugin, with each contact evaluated once where one process holds both spheres
    (``integration.newton``, which that mode keeps by itself under LAMMPS's newton off)."""
    return inputs.plugin is not None and scene.integration.newton


@dataclass(frozen=True)
class ResumePoint:
    """Where a killed run continues: stage index, steps already done in it, the restart file
    (relative to the run folder) its resume block reads."""

    stage_index: int
    steps_done: int
    path: str


def render_deck(scene: Scene, inputs: Inputs, resume: ResumePoint | None = None) -> Deck:
    """Scene to deck, a pure function of its arguments (the outside world is ``inputs``,
    :func:`lmpflow.simulate.inputs.resolve`); with ``resume``, a deck that continues from a cadence
    checkpoint."""
    ctx = model_context(scene, inputs)
    blocks: list[Block] = []
    start = done0 = 0
    if resume is not None:
        done0 = resume.steps_done
        start = resume.stage_index
        blocks.append(Block("resume", "restart",
                            render("restart.lmp.j2", name="resume", path=resume.path, **ctx),
                            reads=resume.path))
    for i, stage in enumerate(scene.stages[start:], start):
        done = resume.steps_done if (resume is not None and i == start) else 0
        blocks.append(_block(stage, ctx, done, inputs.files))
    return Deck(blocks=blocks, vsolid=inputs.vsolid, v0=inputs.v0, engine=inputs.engine,
                start_index=start, steps_done=done0)


def pair_style(deck: Deck) -> str:
    """The pair style the deck's model block uses: ``lmpflow/hooke`` or ``granular``."""
    return PAIR_STYLES[deck.engine]


def _block(stage, ctx: dict, steps_done: int, files: Files) -> Block:
    name = stage.name
    if isinstance(stage, Generate):
        return Block(name, "generate", render("setup.lmp.j2", **ctx))
    if isinstance(stage, Restart):
        path = files.checkpoints[stage.checkpoint] if stage.checkpoint else stage.path
        return Block(name, "restart", render("restart.lmp.j2", name=name, path=path, **ctx),
                     reads=path)
    if isinstance(stage, Checkpoint):
        path = files.checkpoints[name]
        return Block(name, "checkpoint", render("checkpoint.lmp.j2", name=name, path=path),
                     checkpoint=path)
    if isinstance(stage, (Compress, Decompress)):
        sign = -1 if isinstance(stage, Compress) else 1
        template = "compress.lmp.j2" if sign < 0 else "decompress.lmp.j2"
        cap = stage.max_phi if isinstance(stage, Compress) else stage.min_phi
        caps = {"max_phi": cap} if sign < 0 else {"min_phi": cap}
        stop = None if stage.until_phi is not None else f"lf_stop_{name}"
        bound = stage.until_phi if stage.until_phi is not None else cap
        adaptive = None if stage.max_inertial is None else Adaptive(
            stage.max_inertial, stage.strain_rate, float(stage.max_rate or 0.0), sign, bound,
            stage.slow_below_p, stage.slow_max_inertial, in_lammps=bool(ctx["pair_plugin"]))
        adapt = None if adaptive is None or not adaptive.in_lammps else adapt_line(
            adaptive, ctx["sample_every"], ctx["d"], ctx["density"], ctx["kn"], stop)
        text = render(template, name=name, rate=stage.strain_rate,
                      axis_rate=sign * stage.strain_rate / 3.0, until_phi=stage.until_phi,
                      until_p=stage.until_p, check_every=stage.check_every,
                      max_inertial=stage.max_inertial, max_rate=stage.max_rate,
                      adapt_line=adapt, sample_every=ctx["sample_every"], **caps)
        before, line, after = _split_run(text)
        return Block(name, "compress" if sign < 0 else "decompress", before,
                     RunSpec(f"lf_steps_{name}", stop, None, -sign * stage.strain_rate, line,
                             adaptive, stage.check_every), after)
    if isinstance(stage, Relax):
        crit = []
        if stage.until_ke is not None:
            crit.append(f"v_lf_ke_mean<={stage.until_ke!r}")
        if stage.until_p is not None:
            crit.append(f"v_lf_p<={stage.until_p!r}")
        remaining = max(stage.max_steps - steps_done, 0)
        text = render("relax.lmp.j2", name=name, max_steps=remaining, lammps_criteria=crit,
                      until_ek_ep=stage.until_ek_ep, check_every=stage.check_every,
                      sample_every=ctx["sample_every"])
        before, line, after = _split_run(text)
        return Block(name, "relax", before,
                     RunSpec(str(remaining), f"lf_stop_{name}" if crit else None,
                             stage.until_ek_ep, 0.0, line, check_every=stage.check_every),
                     after)
    raise TypeError(f"unknown stage {stage!r}")


def _split_run(text: str) -> tuple[str, str, str]:
    """Split rendered text into (before, its single ``run`` line, after)."""
    lines = text.splitlines(keepends=True)
    idx = [i for i, ln in enumerate(lines) if ln.startswith("run ")]
    if len(idx) != 1:
        raise ValueError("a stage template must contain exactly one run line")
    i = idx[0]
    return "".join(lines[:i]), lines[i], "".join(lines[i + 1:])
