"""Regenerate the golden decks: python tests/golden/regen.py (then read the diff)."""

from pathlib import Path

from lmpflow.deck.render import render_deck
from lmpflow.model import config
from lmpflow.simulate.inputs import resolve

HERE = Path(__file__).parent
PLUGIN = "/opt/lmpflow/lmpflow_hooke.so"  # the plugin's path is an input: a fixed one here
for name in ("default", "chapter"):
    for engine, suffix in (("granular", ".lmp"), ("lmpflow", ".plugin.lmp")):
        scene = config.load(name, [f"integration.pair={engine}"])
        (HERE / f"{name}{suffix}").write_text(
            render_deck(scene, resolve(scene, plugin_file=PLUGIN)).text)
