"""Run plots like the paper's: map with sailed tracks (Fig. 3a), positions and surge speed
over time (Fig. 3b), distance between vessels (Fig. 4)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_map(ax, cmap, route=None):
    """Walls, obstacles and the route (a RouteSpec, or a list of them: one per leader)."""
    for w in cmap.walls:
        ax.plot(w.points[:, 1], w.points[:, 0], color="0.35", lw=3, solid_capstyle="butt")
    for ob in cmap.obstacles:
        o = ob.outline()
        ax.fill(o[:, 1], o[:, 0], color="#c0392b", alpha=0.7, lw=0)
    routes = [] if route is None else (list(route) if isinstance(route, (list, tuple)) else [route])
    for k, r in enumerate(routes):
        wp = np.asarray(r.waypoints)
        if r.closed:
            wp = np.vstack([wp, wp[:1]])
        ax.plot(wp[:, 1], wp[:, 0], "k:", lw=1, label="route" if k == 0 else None)


def _routes(sc) -> list:
    """The distinct routes of a scenario's leaders."""
    out = []
    for v in sc.leaders:
        r = sc.route_of(v)
        if r not in out:
            out.append(r)
    return out


def run_plots(sc, cmap, traces: dict, out_dir: Path) -> list[Path]:
    plt = _plt()
    out = []
    names = list(traces)
    # Fig. 3a: map and tracks (east right, north up)
    fig, ax = plt.subplots(figsize=(8, 6))
    routes = _routes(sc)
    draw_map(ax, cmap, routes)
    for i, n in enumerate(names):
        eta = traces[n]["eta"]
        ax.plot(eta[:, 1], eta[:, 0], color=f"C{i}", lw=1.5, label=n)
        ax.plot(eta[0, 1], eta[0, 0], "o", color=f"C{i}", ms=4)
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{sc.name}: sailed tracks")
    fig.tight_layout()
    p = out_dir / "tracks.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    out.append(p)
    # Fig. 3b: positions and surge speed over time
    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, n in enumerate(names):
        tr = traces[n]
        ax[0].plot(tr["t"], tr["eta"][:, 0], color=f"C{i}", label=n)
        ax[1].plot(tr["t"], tr["eta"][:, 1], color=f"C{i}")
        ax[2].plot(tr["t"], tr["nu"][:, 0], color=f"C{i}")
    for r in routes:
        ax[2].axhline(r.speed, color="k", ls=":", lw=1)
    ax[0].set_ylabel("x north [m]")
    ax[1].set_ylabel("y east [m]")
    ax[2].set_ylabel("surge u [m/s]")
    ax[2].set_xlabel("t [s]")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    p = out_dir / "states.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    out.append(p)
    # Fig. 4: distance between vessels
    if len(names) > 1:
        fig, ax = plt.subplots(figsize=(8, 3.5))
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                d = np.linalg.norm(traces[a]["eta"][:, :2] - traces[b]["eta"][:, :2], axis=1)
                ax.plot(traces[a]["t"], d, label=f"{a}-{b}")
        ax.axhline(sc.guidance.d_safe, color="r", ls="--", lw=1, label="d_safe")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("distance [m]")
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=8)
        fig.tight_layout()
        p = out_dir / "distances.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        out.append(p)
    return out
