"""Figures (matplotlib, Agg). Outer shell: no numeric module imports this one.

Units are converted here, once, for the reader: mm / um for lengths, rad kept
for the pose angles (as in the paper's figures).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

#: One colour per chain / strategy across every figure.
CHAIN_COLOURS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"]
MODEL_COLOURS = {"A": "#d95f02", "B": "#1b9e77"}


def _save(fig, path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def lfni_slices(maps: dict, path, z_values=None) -> Path:
    """LFNI over (beta, gamma) at several z, one row per model, with the GFNI window drawn (Fig. 5).

    maps : name -> (WorkspaceMap, GFNIResult) for a (z, beta, gamma) grid. Each row has
    its own colour scale (the models' LFNI ranges hardly overlap); white is unreachable.
    """
    names = list(maps)
    if z_values is None:  # every z at which some model reaches a sample
        z_values = sorted({round(float(z), 9) for wmap, _ in maps.values()
                           for z, row in zip(wmap.grid.axes[0], wmap.reachable) if row.any()})
    cols = len(z_values)
    fig, axes = plt.subplots(len(names), cols, figsize=(2.2 * cols + 1.2, 2.5 * len(names)), squeeze=False,
                             constrained_layout=True)
    for r, name in enumerate(names):
        wmap, res = maps[name]
        b, g = wmap.grid.axes[1], wmap.grid.axes[2]
        db, dg = wmap.grid.step[1], wmap.grid.step[2]
        finite = wmap.lfni[np.isfinite(wmap.lfni)]
        vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        im = None
        for c, z in enumerate(z_values):
            ax = axes[r, c]
            k = int(np.argmin(np.abs(wmap.grid.axes[0] - z)))
            L = np.where(np.isfinite(wmap.lfni[k]), wmap.lfni[k], np.nan)
            im = ax.pcolormesh(g, b, np.ma.masked_invalid(L), vmin=vmin, vmax=vmax, cmap="viridis", shading="nearest")
            if res.finite and res.lower[0] - 1e-9 <= z <= res.upper[0] + 1e-9:
                ax.add_patch(Rectangle((res.lower[2] - dg / 2, res.lower[1] - db / 2),
                                       res.upper[2] - res.lower[2] + dg, res.upper[1] - res.lower[1] + db,
                                       fill=False, ec="red", lw=1.8))
            ax.set_title(f"{name}: z = {z:.2f} m", fontsize=9)
            ax.set_xlabel("gamma [rad]", fontsize=8)
            ax.set_aspect("equal")
            if c == 0:
                ax.set_ylabel("beta [rad]", fontsize=8)
            ax.tick_params(labelsize=7)
        label = f"LFNI of {name} [-]" + (f"; GFNI {res.value:.4f}" if res.finite else "")
        fig.colorbar(im, ax=axes[r, :], shrink=0.9, label=label)
    fig.suptitle("LFNI over the reachable workspace (white: unreachable); red: the GFNI-optimal window", fontsize=10)
    return _save(fig, path)


def convergence(results: dict, path, reference: float | None = None) -> Path:
    """Best GFNI so far against evaluations, one line per optimiser run."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for label, res in results.items():
        h = np.asarray(res.history)
        ok = np.isfinite(h[:, 1])
        ax.step(h[ok, 0], h[ok, 1], where="post", label=f"{label}: {res.gfni:.5f}")
    if reference is not None:
        ax.axhline(reference, color="k", ls="--", lw=1, label=f"paper's lambda*: {reference:.5f}")
    ax.set_xscale("log")
    ax.set_xlabel("GFNI evaluations")
    ax.set_ylabel("best GFNI [-]")
    ax.legend(fontsize=8)
    ax.set_title("GFNI optimisation from lambda0")
    return _save(fig, path)
