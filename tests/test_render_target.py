"""``lmpflow render -o DECK``: the target is checked before any work, a user's file beside it is
never replaced, nothing is left half written, and the plugin's copy beside a deck is a file of
its own (not a hard link to the cached build), read-only, so that writing into it changes no
other folder and not the cache.

Through the real CLI (``lmpflow render``, a subprocess) and the real plugin build, on a
60-sphere scene (the gas takes milliseconds).
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

from lmpflow.deck.folder import READ_ONLY, install_plugin
from lmpflow.deck.render import beside
from lmpflow.io.folder import DATA, DECK, PLUGIN
from lmpflow.model import config
from lmpflow.simulate import plugin
from lmpflow.simulate.inputs import resolve

LMPFLOW = Path(sys.executable).parent / "lmpflow"
SCENE = ["default", "--set", "particles.n=60", "--set", "integration.pair=lmpflow"]


def _render(out: str | Path, env: dict[str, str] | None = None
            ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(LMPFLOW), "render", *SCENE, "-o", str(out)], capture_output=True,
                          text=True, timeout=600, env=env)


def _built() -> Path:
    return plugin.path()


def test_a_users_initial_data_beside_the_target_is_kept_and_named(tmp_path):
    """A data file of other content beside the deck is refused with one line naming it and exit
    code 2; it keeps its bytes, and nothing else is written (no deck, no plugin copy, no
    temporary file)."""
    mine = tmp_path / DATA
    mine.write_text("my own data file\n")
    done = _render(tmp_path / DECK)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert str(mine) in done.stderr and "other content" in done.stderr
    assert mine.read_text() == "my own data file\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [DATA]


def test_a_plugin_copy_of_other_content_is_kept_and_named(tmp_path):
    """Likewise a file of other content where the plugin's copy goes."""
    other = tmp_path / PLUGIN
    other.write_bytes(b"not lmpflow's plugin")
    done = _render(tmp_path / DECK)
    assert done.returncode == 2 and str(other) in done.stderr, done.stderr
    assert other.read_bytes() == b"not lmpflow's plugin"
    assert sorted(p.name for p in tmp_path.iterdir()) == [PLUGIN]


def test_the_same_files_again_are_fine(tmp_path):
    """Rendering the same scene into its folder again succeeds: its data file and plugin copy
    are this deck's (equal content), and the deck is replaced."""
    assert _render(tmp_path / DECK).returncode == 0
    before = {n: (tmp_path / n).read_bytes() for n in (DECK, DATA, PLUGIN)}
    (tmp_path / DECK).write_text("an older deck\n")
    again = _render(tmp_path / DECK)
    assert again.returncode == 0, again.stderr
    assert {n: (tmp_path / n).read_bytes() for n in (DECK, DATA, PLUGIN)} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [DECK, DATA, PLUGIN]


def test_a_target_that_cannot_be_made_is_one_line_and_exit_2_before_any_work(tmp_path):
    """``-o /proc/nope/deck.lmp`` (no folder can be made in /proc), a path below a file, and a
    folder in the deck's place: one line naming the path, exit code 2, no traceback, and no
    work done: the plugin is not even built (an empty cache stays empty), nothing is made."""
    cache = tmp_path / "cache"
    env = {**os.environ, "LMPFLOW_CACHE": str(cache)}
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_folder").mkdir()
    for target in ("/proc/nope/deck.lmp", tmp_path / "a_file" / "sub" / DECK,
                   tmp_path / "a_folder"):
        done = _render(target, env)
        assert done.returncode == 2, (target, done.stderr)
        assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
        assert done.stderr.startswith(f"lmpflow: -o {target}"), done.stderr
    assert not cache.exists()
    assert not Path("/proc/nope").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "a_folder"]
    assert list((tmp_path / "a_folder").iterdir()) == []


def test_a_new_target_folder_gets_the_deck_and_its_files(tmp_path):
    """A target in folders that do not exist yet: they are made, and hold the deck, the gas and
    the plugin's copy only (no temporary file)."""
    done = _render(tmp_path / "a" / "b" / DECK)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (tmp_path / "a" / "b").iterdir()) == [DECK, DATA, PLUGIN]


def _check_own_copy(copy: Path) -> None:
    """``copy`` is the built plugin's bytes in a file of its own, read-only; writing into it
    (as ``cp other.so lmpflow_hooke.so`` does: open, truncate, write) either is refused (a
    user other than root) or changes that file alone: the cache keeps its build."""
    built = _built()
    cached = built.read_bytes()
    st, sb = copy.stat(), built.stat()
    assert (st.st_dev, st.st_ino) != (sb.st_dev, sb.st_ino)
    assert st.st_nlink == 1
    assert stat.S_IMODE(st.st_mode) == READ_ONLY
    assert copy.read_bytes() == cached
    try:
        with open(copy, "wb") as f:  # root writes a read-only file; others may not
            f.write(b"another plugin")
    except PermissionError:
        assert os.geteuid() != 0
        assert copy.read_bytes() == cached
    else:
        assert copy.read_bytes() == b"another plugin"
    assert built.read_bytes() == cached


def test_the_render_folders_plugin_is_its_own_read_only_copy(tmp_path):
    done = _render(tmp_path / DECK)
    assert done.returncode == 0, done.stderr
    _check_own_copy(tmp_path / PLUGIN)


def test_the_run_folders_plugin_is_its_own_read_only_copy(tmp_path):
    """What ``lmpflow run`` places in a run folder (:func:`install_plugin`, the runner's call):
    its own read-only copy; placed again (a resume), it replaces the folder's copy whole,
    also an older lmpflow's hard link to the cache (unlinked, not written into)."""
    s = config.load("default", ["particles.n=60", "integration.pair=lmpflow"])
    inputs = beside(resolve(s), PLUGIN)
    assert Path(inputs.plugin or "") == _built()
    link = tmp_path / PLUGIN
    os.link(_built(), link)  # as an older lmpflow placed it
    links = _built().stat().st_nlink
    assert install_plugin(inputs, tmp_path) == link
    assert _built().stat().st_nlink == links - 1
    _check_own_copy(link)
    assert install_plugin(inputs, tmp_path) == link  # a resume: the right plugin again
    assert link.read_bytes() == _built().read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == [PLUGIN]

