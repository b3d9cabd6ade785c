"""The notebooks (issue 31 item 7) are tutorials that run: each executes top to bottom, small.

Each ``notebooks/NAME.py`` (jupytext percent format, the file to edit) is paired with
``notebooks/NAME.ipynb`` (what Jupyter opens and the documentation site renders, committed
with its outputs; regenerate both with ``jupytext --to ipynb notebooks/NAME.py`` and an
execution, e.g. ``jupyter nbconvert --to notebook --execute --inplace``). The test checks
the pair holds the same cells, that the committed outputs are there (figures, no error) and
pass the notebook's checks, then runs the ``.ipynb`` through a real kernel (nbclient,
ipykernel) in a scratch folder and applies the same checks to the fresh outputs: each
notebook's key numbers against what physics or an independent computation allows.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")
nbclient = pytest.importorskip("nbclient")
nbformat = pytest.importorskip("nbformat")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


def _number(pattern: str, text: str) -> list[float]:
    m = re.search(pattern, text)
    assert m, f"no {pattern!r} in the output:\n{text}"
    return [float(g) for g in m.groups()]


def _quickstart(text: str) -> None:
    """A scene from scratch: its run has samples; phi_J lies between random loose and the
    polydisperse frictionless limit; C_J between the isostatic bounds d + 1 = 4 (mu ->
    infinity) and 2d = 6 (mu = 0), with the errors the summary gives."""
    assert _number(r"(\d+) samples;", text)[0] > 100
    phi, err = _number(r"phi_J = ([\d.]+) ± ([\d.e-]+)", text)
    assert 0.55 < phi < 0.70 and 0 < err < 0.01
    c, cerr = _number(r"C_J = ([\d.]+) ± ([\d.e-]+)", text)
    assert 4.0 - 2 * cerr <= c <= 6.0 + 2 * cerr


def _transitions(text: str) -> None:
    """The window is sampled; the snapshots compared differ; the export holds every
    particle (a LAMMPS dump: 9 header lines, then one line per particle)."""
    assert _number(r"window: (\d+) samples", text)[0] > 100
    gained, lost, moved, n = _number(r"(\d+) contacts gained, (\d+) lost, (\d+) of (\d+) "
                                     "particles", text)
    assert gained + lost > 0 and 0 < moved <= n == 200
    assert _number(r"changes.dump - (\d+) lines", text)[0] == 9 + 200


def _study(text: str) -> None:
    """Both frictions analysed, each with a phi_J in the physical range."""
    assert "2 runs analysed" in text
    phis = [float(v) for v in re.findall(r"mu = [\d.]+: phi_J = ([\d.]+)", text)]
    assert len(phis) == 2 and all(0.5 < v < 0.7 for v in phis), text


def _external(text: str) -> None:
    """A dump of plain LAMMPS: the pressure lmpflow computes from the dump's overlaps agrees
    with LAMMPS's own virial pressure in the jammed (quasi-static) frames."""
    frames, median, largest = _number(r"(\d+) jammed frames: dump p and LAMMPS virial p "
                                      r"differ by ([\d.]+) % \(median\), ([\d.]+) %", text)
    assert frames >= 2 and median < 2.0 and largest < 5.0


CHECKS: dict[str, Callable[[str], None]] = {"quickstart": _quickstart,
                                            "transitions": _transitions,
                                            "study": _study, "external": _external}


def _sources(nb) -> list[tuple[str, str]]:
    return [(c.cell_type, c.source.strip()) for c in nb.cells]


def _outputs(nb) -> list[dict]:
    return [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]


def _check_outputs(name: str, nb) -> None:
    outs = _outputs(nb)
    errors = [o for o in outs if o.get("output_type") == "error"]
    assert not errors, f"{name}: {errors[0].get('ename')}: {errors[0].get('evalue')}"
    assert any("image/png" in o.get("data", {}) for o in outs), f"{name}: draws no figure"
    text = "".join(o.get("text", "") for o in outs if o.get("output_type") == "stream")
    CHECKS[name](text)


@pytest.mark.parametrize("name", sorted(CHECKS))
def test_the_committed_notebook_is_paired_and_holds_its_outputs(name):
    script = jupytext.read(NOTEBOOKS / f"{name}.py")
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    assert _sources(nb) == _sources(script), f"{name}.ipynb is out of date: jupytext --to ipynb"
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("outputs") for c in code[1:]), f"{name}.ipynb: a cell without outputs"
    prose = [c for c in nb.cells if c.cell_type == "markdown"]
    assert len(prose) >= len(code) - 1, f"{name}: prose between the cells"
    _check_outputs(name, nb)


@pytest.mark.parametrize("name", sorted(CHECKS))
def test_the_notebook_runs_top_to_bottom(name, tmp_path):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError, with the cell and traceback, on a failure
    _check_outputs(name, nb)
