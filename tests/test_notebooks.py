"""The notebooks (issue 13 item 3) execute top to bottom on scaled-down inputs.

Each ``notebooks/NAME.py`` (jupytext percent format, the file to edit) is paired with
``notebooks/NAME.ipynb`` (what Jupyter opens; regenerate with ``jupytext --to ipynb
notebooks/*.py``). The test checks the pair holds the same cells and runs the ``.ipynb``
through a real kernel (nbclient, ipykernel) with ``LMPFLOW_NOTEBOOK_SMALL=1``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NAMES = ("quickstart", "transitions", "study", "external")


def _sources(nb) -> list[tuple[str, str]]:
    return [(c.cell_type, c.source.strip()) for c in nb.cells]


@pytest.mark.parametrize("name", NAMES)
def test_the_notebook_runs_top_to_bottom(name, tmp_path, monkeypatch):
    script = jupytext.read(NOTEBOOKS / f"{name}.py")
    nb = jupytext.read(NOTEBOOKS / f"{name}.ipynb")
    assert _sources(nb) == _sources(script), f"{name}.ipynb is out of date: jupytext --to ipynb"
    monkeypatch.setenv("LMPFLOW_NOTEBOOK_SMALL", "1")
    client = nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError, with the cell and traceback, on a failure
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert images, "every notebook draws"
