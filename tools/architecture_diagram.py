"""Draw docs/images/architecture.svg from the LAYERS table of tests/test_architecture.py.

The picture and the rule the test enforces come from one table, so they cannot drift (the test holds
the committed SVG equal to :func:`svg` of its table). Plain SVG text, no plotting library: the output
depends on the table alone, byte for byte.

    python tools/architecture_diagram.py          # rewrite docs/images/architecture.svg
"""

from __future__ import annotations

import importlib.util
import sys
from html import escape
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "images" / "architecture.svg"

WIDTH, ROW, GAP, TOP, LEFT = 1060, 44, 10, 70, 64
BOX_W, BOX_GAP = 104, 8
FILL = ("#e8eaf6", "#f3f4fb")  # alternate bands


def svg(layers) -> str:
    """The diagram of ``layers`` ((packages, what the layer owns), bottom -> top) as SVG text: one band
    per layer, the top layer first, its packages as boxes, an arrow saying imports point down."""
    n = len(layers)
    height = TOP + n * (ROW + GAP) + 28
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" '
           'font-family="DejaVu Sans, Helvetica, Arial, sans-serif" font-size="13">',
           f'<rect width="{WIDTH}" height="{height}" fill="#ffffff"/>',
           '<text x="16" y="26" font-size="17" font-weight="bold" fill="#1a237e">redkin\'s layers, bottom to top</text>',
           '<text x="16" y="48" fill="#263238">a module imports its own package or a lower layer: never another package '
           'of its own layer, never a higher one</text>',
           '<defs><marker id="head" markerWidth="10" markerHeight="10" refX="9" refY="5" orient="auto">'
           '<path d="M0,0 L10,5 L0,10 z" fill="#3949ab"/></marker></defs>']
    for row, k in enumerate(range(n - 1, -1, -1)):  # the top layer first
        packages, owns = layers[k]
        y = TOP + row * (ROW + GAP)
        out.append(f'<rect x="{LEFT}" y="{y}" width="{WIDTH - LEFT - 16}" height="{ROW}" rx="6" fill="{FILL[k % 2]}" '
                   'stroke="#9fa8da"/>')
        out.append(f'<text x="{LEFT - 10}" y="{y + ROW / 2 + 5:g}" text-anchor="end" fill="#5c6bc0">{k}</text>')
        x = LEFT + 10
        for name in packages:
            out.append(f'<rect x="{x}" y="{y + 8}" width="{BOX_W}" height="{ROW - 16}" rx="4" fill="#ffffff" stroke="#3949ab"/>')
            out.append(f'<text x="{x + BOX_W / 2:g}" y="{y + ROW / 2 + 5:g}" text-anchor="middle" '
                       f'font-family="DejaVu Sans Mono, Menlo, monospace" fill="#1a237e">{escape(name)}</text>')
            x += BOX_W + BOX_GAP
        x = max(x, LEFT + 10 + 3 * (BOX_W + BOX_GAP)) + 6
        out.append(f'<text x="{x}" y="{y + ROW / 2 + 5:g}" fill="#263238">{escape(owns)}</text>')
    bottom = TOP + n * (ROW + GAP) - GAP
    out.append(f'<line x1="28" y1="{TOP + 4}" x2="28" y2="{bottom - 12}" stroke="#3949ab" stroke-width="3" marker-end="url(#head)"/>')
    out.append(f'<text x="22" y="{(TOP + bottom) / 2:g}" transform="rotate(-90 22 {(TOP + bottom) / 2:g})" '
               'text-anchor="middle" fill="#3949ab">imports</text>')
    out.append(f'<text x="16" y="{height - 10}" font-size="11" fill="#607d8b">drawn by tools/architecture_diagram.py from '
               'LAYERS in tests/test_architecture.py, which enforces it</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def layers_of_the_test():
    """LAYERS of tests/test_architecture.py (loaded from its file: the test is the rule's one source)."""
    name = "redkin_test_architecture"
    spec = importlib.util.spec_from_file_location(name, ROOT / "tests" / "test_architecture.py")
    module = sys.modules[name] = importlib.util.module_from_spec(spec)  # registered first: its dataclass looks it up
    spec.loader.exec_module(module)
    return module.LAYERS


def main() -> None:
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(svg(layers_of_the_test()))
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
