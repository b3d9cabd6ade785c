"""lmpflow: slow-compression studies of jammed frictional sphere packings with LAMMPS.

The flow is describe (:mod:`lmpflow.config`) -> render (:mod:`lmpflow.deck`) -> run
(:mod:`lmpflow.runner`) -> observe (:mod:`lmpflow.observe`, :mod:`lmpflow.store`) -> analyse
(:mod:`lmpflow.summary`, :mod:`lmpflow.plot`). Importing lmpflow does not import LAMMPS.
"""

__version__ = "0.1.0"

from .config import ConfigError, Scene, load  # noqa: E402

__all__ = ["ConfigError", "Scene", "__version__", "load", "render", "run", "summary"]


def render(scene: "Scene") -> str:
    """Deck text of a scene (no files, no LAMMPS)."""
    from .deck import render_deck

    return render_deck(scene).text


def run(scene: "Scene", out: str, *, resume: bool = False, progress: bool = True):
    """Run a scene into the folder ``out``; returns the :class:`~lmpflow.runner.RunResult`."""
    from .runner import run as _run

    return _run(scene, out, resume=resume, progress=progress)


def summary(run_dir: str, **kwargs) -> dict:
    """The summary of a finished run (see :func:`lmpflow.summary.summarize`)."""
    from .summary import summarize_run

    return summarize_run(run_dir, **kwargs)
