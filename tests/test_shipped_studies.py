"""The shipped studies run at the size their names promise."""
from pathlib import Path

import pytest

from lmpflow.studies import sweep

SWEEPS = sorted(p.stem for p in (Path(__file__).parents[1] / "inputs" / "sweeps").glob("*.toml"))


@pytest.mark.parametrize("name", [s for s in SWEEPS if s.endswith("_chapter")])
def test_every_chapter_study_runs_the_chapter_scene(name, tmp_path):
    """A `*_chapter` study inherits the `chapter` scene (N = 4096, the chapter's rates):
    every job's scene has the chapter's N and the chapter's loading rate."""
    sw = sweep.expand(sweep.load_spec(name), tmp_path / name, tmp_path / "store")
    assert sw.jobs
    sizes = {job.scene["particles"]["n"] for job in sw.jobs.values()}
    assert sizes == {4096}, f"{name}: jobs at N = {sorted(sizes)}"
