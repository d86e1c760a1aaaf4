"""Plots of depth profiles: cartesian and polar, minima marked, the paper's model overlaid."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from pegtube.geometry.profile import DepthProfile


def _mark_minima(ax: Axes, p: DepthProfile, polar: bool, count: int = 2) -> None:
    idx = p.minima()[:count]
    for rank, i in enumerate(idx):
        a, d = p.alpha_deg[i], p.depth_mm[i]
        x = np.deg2rad(a) if polar else a
        ax.plot([x], [d], "v" if rank == 0 else "^", ms=9,
                color="crimson" if rank == 0 else "darkorange", zorder=5,
                label=f"{'deepest' if rank == 0 else 'second'} min {a:.1f}°, {d:.3f} mm")


def profile_figure(
    exact: DepthProfile,
    paper: DepthProfile | None = None,
    *,
    measured: tuple[np.ndarray, np.ndarray] | None = None,
    title: str = "",
    hole_direction_deg: float | None = None,
) -> Figure:
    """A two-panel figure (cartesian, polar) of one depth profile.

    Args:
        exact: the exact-model profile (1-D).
        paper: optional paper-model profile on the same angles, overlaid dashed.
        measured: optional (alpha_deg, depth_mm) of a measured profile, drawn as dots.
        title: figure title.
        hole_direction_deg: true hole direction, drawn as a vertical line / ray.
    """
    fig = plt.figure(figsize=(11, 4.6))
    ax = fig.add_subplot(1, 2, 1)
    axp = fig.add_subplot(1, 2, 2, projection="polar")
    for a, polar in ((ax, False), (axp, True)):
        x = np.deg2rad(exact.alpha_deg) if polar else exact.alpha_deg
        if measured is not None:
            mx = np.deg2rad(measured[0]) if polar else measured[0]
            a.plot(mx, measured[1], ".", ms=2.5, color="0.45", label="measured")
        a.plot(x, exact.depth_mm, "-", lw=1.6, color="tab:blue", label="exact model")
        if paper is not None:
            a.plot(x, paper.depth_mm, "--", lw=1.2, color="tab:green", label="paper (Alg. III.1)")
        if hole_direction_deg is not None:
            if polar:
                lo = float(np.nanmin(exact.depth_mm))
                hi = float(np.nanmax(exact.depth_mm))
                a.plot([np.deg2rad(hole_direction_deg)] * 2, [lo, hi], ":", color="k")
            else:
                a.axvline(hole_direction_deg, ls=":", color="k", label="true hole direction")
        _mark_minima(a, exact, polar)
    ax.set_xlabel("rotation angle α [deg]")
    ax.set_ylabel("cap-centre depth c_z [mm]")
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    lo, hi = float(np.nanmin(exact.depth_mm)), float(np.nanmax(exact.depth_mm))
    axp.set_ylim(lo - 0.25 * (hi - lo + 1e-9), hi + 0.05 * (hi - lo + 1e-9))  # radius; negative too
    axp.set_title("polar: radius = depth [mm] (origin below the deepest point)", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def save(fig: Figure, path: str | Path) -> Path:
    """Write a figure (format from the suffix) and close it."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def locate_figure(alpha_deg: np.ndarray, depth_mm: np.ndarray, estimate: object,
                  model: DepthProfile | None, title: str = "") -> Figure:
    """Measured profile, the fitted exact model (when the method gives an offset), and the choice.

    Args:
        alpha_deg, depth_mm: the measured samples.
        estimate: a :class:`pegtube.estimation.HoleEstimate`.
        model: the exact profile at the estimated offset, bias added, or None.
    """
    fig, ax = plt.subplots(figsize=(9, 4.4))
    ax.plot(np.mod(alpha_deg, 360.0), depth_mm, ".", ms=3, color="0.4", label="measured")
    if model is not None:
        ax.plot(model.alpha_deg, model.depth_mm, "-", color="tab:blue", lw=1.5,
                label="fitted exact model")
    hd = getattr(estimate, "hole_direction_deg", float("nan"))
    rej = getattr(estimate, "rejected_direction_deg", None)
    if np.isfinite(hd):
        ax.axvline(hd, color="crimson", lw=1.5,
                   label=f"chosen: hole at {hd:.1f}° ({getattr(estimate, 'method', '')})")
    if rej is not None:
        ax.axvline(rej, color="darkorange", ls="--", lw=1.2, label=f"rejected: {rej:.1f}°")
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    ax.set_xlabel("rotation angle α [deg]")
    ax.set_ylabel("cap-centre depth [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig
