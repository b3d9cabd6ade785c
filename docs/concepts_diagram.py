"""Draw the concepts picture of the README (``docs/guide/img/concepts.svg``): a scene's stages,
its prepare part and its branch, the window, and how a study shares prepares between runs.

Plain SVG written by hand (no dependency); ``tests/test_docs.py`` checks that the committed
file is what this script writes. Usage: ``python docs/concepts_diagram.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from xml.sax.saxutils import escape

OUT = Path(__file__).resolve().parent / "guide" / "img" / "concepts.svg"
CHAR, SUB = 7.4, 6.2   # px per character of 12 px and 10 px sans-serif (generous estimates)
PREPARE, CHECK, BRANCH, WINDOW, INK = "#dbe8f6", "#fbe3c4", "#dcf0dc", "#b9e3b9", "#333"


def _box(x: float, y: float, title: str, sub: str, fill: str, bold: bool = False
         ) -> tuple[str, float]:
    """A stage box at (x, y): its name and type; returns the SVG and its width."""
    w = max(len(title) * CHAR, len(sub) * SUB) + 16
    weight = ' font-weight="bold"' if bold else ""
    svg = (f'<rect x="{x:.0f}" y="{y:.0f}" width="{w:.0f}" height="40" rx="6" fill="{fill}" '
           f'stroke="{INK}" stroke-width="{1.6 if bold else 1}"/>'
           f'<text x="{x + w / 2:.0f}" y="{y + 17:.0f}" text-anchor="middle"{weight}>'
           f'{escape(title)}</text>'
           f'<text x="{x + w / 2:.0f}" y="{y + 32:.0f}" text-anchor="middle" font-size="10" '
           f'fill="#555">{escape(sub)}</text>')
    return svg, w


def _arrow(x1: float, y1: float, x2: float, y2: float) -> str:
    return (f'<line x1="{x1:.0f}" y1="{y1:.0f}" x2="{x2:.0f}" y2="{y2:.0f}" stroke="{INK}" '
            'stroke-width="1.2" marker-end="url(#a)"/>')


def _brace(x1: float, x2: float, y: float, label: str, centred: bool = True) -> str:
    """A bracket under [x1, x2] at height y with a label below it (centred, or from x1)."""
    at = f'x="{(x1 + x2) / 2:.0f}" text-anchor="middle"' if centred else f'x="{x1 + 4:.0f}"'
    return (f'<path d="M{x1:.0f},{y:.0f} v6 H{x2:.0f} v-6" fill="none" stroke="{INK}"/>'
            f'<text {at} y="{y + 20:.0f}">{escape(label)}</text>')


def svg() -> str:
    """The picture, as SVG text."""
    parts: list[str] = []
    gap = 20
    # the main branch (branch 0): the prepare part
    main = [("generate", "gas, φ 0.1", PREPARE), ("gas", "to φ 0.5", PREPARE),
            ("relax", "KE → 0", PREPARE), ("load", "to p_z", PREPARE),
            ("pz", "checkpoint", CHECK), ("load_max", "to φ 0.70", PREPARE)]
    x, y1 = 20.0, 66.0
    xs: dict[str, tuple[float, float]] = {}
    for i, (name, kind, fill) in enumerate(main):
        box, w = _box(x, y1, name, kind, fill)
        parts.append(box)
        xs[name] = (x, w)
        if i:
            parts.append(_arrow(x - gap + 2, y1 + 20, x - 2, y1 + 20))
        x += w + gap
    prepare_end = x - gap
    # the branch (branch 1): restart from the checkpoint, then the window and the unloading
    px, pw = xs["pz"]
    y2 = 184.0
    x = px
    branch = [("branch", "restart from pz", BRANCH, False),
              ("window", "p_z → p_z + 0.004", WINDOW, True),
              ("unload", "until p ≈ 0", BRANCH, False)]
    for i, (name, kind, fill, bold) in enumerate(branch):
        box, w = _box(x, y2, name, kind, fill, bold)
        parts.append(box)
        xs[name] = (x, w)
        if i:
            parts.append(_arrow(x - gap + 2, y2 + 20, x - 2, y2 + 20))
        x += w + gap
    branch_end = x - gap
    bx, bw = xs["branch"]
    parts.append(f'<path d="M{px + pw / 2:.0f},{y1 + 40:.0f} V{y2 - 14:.0f}" fill="none" '
                 f'stroke="{INK}" stroke-width="1.2" stroke-dasharray="4 3" '
                 'marker-end="url(#a)"/>')
    parts.append(f'<text x="{px + pw / 2 + 8:.0f}" y="{y2 - 34:.0f}" font-size="11" '
                 'fill="#555">read_restart</text>')
    parts.append(_brace(20, prepare_end, y1 + 46, "prepare: every stage before the last restart",
                        centred=False))
    parts.append(_brace(bx, branch_end, y2 + 46, "branch: from the last restart on"))
    wx, ww = xs["window"]
    parts.append(f'<text x="{wx + ww / 2:.0f}" y="{y2 - 6:.0f}" text-anchor="middle" '
                 'font-size="11" font-weight="bold">the window: events counted here</text>')
    width = max(prepare_end, branch_end) + 20
    # the study: one prepare serves many branches; everything lands in the store
    y3 = 276.0
    parts.append(f'<text x="20" y="{y3:.0f}" font-weight="bold">A study (sweep)</text>')
    lines = ["= a base scene × axes (material.mu = [0, 0.1, 1], ...): one run each.",
             "Prepares and branches are cached in store/ under a hash of their parameters:",
             "runs that differ only after the checkpoint share one prepare.",
             "Each run is a run folder: observables.h5, state.json, deck.lmp, checkpoints/."]
    for k, text in enumerate(lines):
        parts.append(f'<text x="{20 + (118 if k == 0 else 0)}" y="{y3 + 18 * k:.0f}">'
                     f'{escape(text)}</text>')
    parts.insert(0, '<text x="20" y="22" font-weight="bold">A scene</text>'
                    '<text x="82" y="22">= [material] [particles] [integration] [output] + '
                    '[[stages]], run in order.</text>'
                    '<text x="82" y="40" font-size="11" fill="#555">Shown: the shipped '
                    'default. A preset changes the time step and the rates of named '
                    'stages.</text>')
    height = y3 + 18 * len(lines) + 6
    head = (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
            f'viewBox="0 0 {width:.0f} {height:.0f}" font-family="DejaVu Sans, Arial, '
            f'sans-serif" font-size="12" fill="{INK}">'
            '<defs><marker id="a" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" '
            f'markerHeight="7" orient="auto"><path d="M0,0 L10,5 L0,10 z" fill="{INK}"/>'
            '</marker></defs>'
            f'<rect width="{width:.0f}" height="{height:.0f}" fill="white"/>')
    return head + "\n" + "\n".join(parts) + "\n</svg>\n"


def main() -> int:
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(svg())
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
