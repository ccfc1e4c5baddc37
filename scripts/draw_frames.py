"""Draw docs/frames.png: the ship axes (F_X, F_Y) and the rudder-fixed axes (F_T, F_N) of a campaign.

Run from the repository root:  python scripts/draw_frames.py
Seen from above, x forward (up the page), y to starboard (right), delta > 0 trailing edge to port.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

OUT = Path(__file__).resolve().parents[1] / "docs" / "frames.png"


def draw(path: Path = OUT, delta_deg: float = 25.0) -> Path:
    d = np.deg2rad(delta_deg)
    fig = Figure(figsize=(5.2, 5.6))
    ax = fig.subplots()
    # page coordinates: right = +y (starboard), up = +x (forward)
    chord = np.array([np.sin(d), np.cos(d)])  # the chord towards the leading edge, (y, x) on the page
    normal = np.array([np.cos(d), -np.sin(d)])  # normal, +y at delta = 0
    le, te = 0.45 * chord, -0.75 * chord
    t = np.linspace(0, 1, 60)
    thick = 0.09 * np.sqrt(np.maximum(t * (1 - t), 0)) * 2
    line = le[None, :] + (te - le)[None, :] * t[:, None]
    ax.fill(
        np.r_[line[:, 0] + thick * normal[0], line[::-1, 0] - thick[::-1] * normal[0]],
        np.r_[line[:, 1] + thick * normal[1], line[::-1, 1] - thick[::-1] * normal[1]],
        color="0.8",
        ec="0.3",
    )
    ax.plot([0], [0], "ko", ms=4)
    arrow = dict(width=0.012, head_width=0.05, length_includes_head=True)
    ax.arrow(0, 0, 0, 0.9, color="C0", **arrow)
    ax.arrow(0, 0, 0.9, 0, color="C0", **arrow)
    ax.text(0.03, 0.92, "F_X (x forward)", color="C0")
    ax.text(0.92, -0.08, "F_Y\n(y starboard)", color="C0", va="top")
    ax.arrow(0, 0, *(0.75 * chord), color="C3", **arrow)
    ax.arrow(0, 0, *(0.75 * normal), color="C3", **arrow)
    ax.text(*(0.8 * chord + [0.02, 0.0]), "F_T (along the chord,\nto the leading edge)", color="C3")
    ax.text(*(0.8 * normal + [0.0, -0.05]), "F_N", color="C3", va="top")
    a = np.linspace(np.pi / 2, np.pi / 2 - d, 30)
    ax.plot(0.55 * np.cos(a), 0.55 * np.sin(a), "k-", lw=0.8)
    ax.text(0.3, 0.4, f"delta = {delta_deg:g} deg", fontsize=9)
    ax.text(-0.95, -0.95, "trailing edge to port: delta > 0", fontsize=8)
    ax.set_xlim(-1.0, 1.2)
    ax.set_ylim(-1.05, 1.1)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title("F_X = F_T cos(delta) - F_N sin(delta)\nF_Y = F_T sin(delta) + F_N cos(delta)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


if __name__ == "__main__":
    print(f"wrote {draw()}")
