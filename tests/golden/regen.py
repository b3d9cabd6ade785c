"""Regenerate the golden decks: python tests/golden/regen.py (then read the diff)."""

from pathlib import Path

from lmpflow import config
from lmpflow.deck import render_deck

HERE = Path(__file__).parent
for name in ("default", "chapter"):
    scene = config.load(name, ["integration.pair=granular"])  # the plugin path is per machine
    (HERE / f"{name}.lmp").write_text(render_deck(scene).text)
