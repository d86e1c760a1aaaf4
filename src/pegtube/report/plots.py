"""Plots of depth profiles: cartesian and polar, minima marked, the paper's model overlaid."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.projections.polar import PolarAxes

from pegtube.geometry.profile import DepthProfile


def _alpha_axis(ax: Axes) -> None:
    """The rotation-angle x axis shared by every cartesian profile plot."""
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    ax.set_xlabel("rotation angle α [deg]")
    ax.set_ylabel("cap-centre depth [mm]")
    ax.grid(alpha=0.3)


def polar_radius(axes: Axes, lo: float, hi: float, n_ticks: int = 3, label_deg: float = 100.0) -> float:
    """Set up a polar axis whose radius is (value - lo) >= 0, with a small hole at the centre.

    Radial ticks are few, non-negative and set off to one side; returns ``lo``, to subtract from
    what is plotted. The caller says in the title what the radius is.
    """
    ax = cast(PolarAxes, axes)
    span = max(hi - lo, 1e-9)
    ax.set_rorigin(-0.15 * span)
    ax.set_ylim(0.0, 1.04 * span)
    step = float(f"{span / n_ticks:.1g}")
    ticks = np.arange(step, span * 1.0001, step)[:n_ticks]
    ax.set_yticks(ticks)
    ax.set_yticklabels([f"{t:g}" for t in ticks], fontsize=7)
    ax.set_rlabel_position(label_deg)
    ax.set_thetagrids(np.arange(0, 360, 45), [f"{a}°" for a in range(0, 360, 45)], fontsize=8)
    return lo


def _mark_minima(ax: Axes, p: DepthProfile, polar: bool, count: int = 2, base: float = 0.0) -> None:
    idx = p.minima()[:count]
    for rank, i in enumerate(idx):
        a, d = p.alpha_deg[i], p.depth_mm[i]
        x = np.deg2rad(a) if polar else a
        ax.plot([x], [d - base], "v" if rank == 0 else "^", ms=9,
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
    fig = plt.figure(figsize=(11, 5.0), layout="constrained")
    ax = fig.add_subplot(1, 2, 1)
    axp = fig.add_subplot(1, 2, 2, projection="polar")
    vals = [exact.depth_mm] + ([measured[1]] if measured is not None else [])
    lo = float(min(np.nanmin(v) for v in vals))
    hi = float(max(np.nanmax(v) for v in vals))
    base_p = polar_radius(axp, lo, hi)
    for a, polar in ((ax, False), (axp, True)):
        x = np.deg2rad(exact.alpha_deg) if polar else exact.alpha_deg
        base = base_p if polar else 0.0
        if measured is not None:
            mx = np.deg2rad(measured[0]) if polar else measured[0]
            a.plot(mx, np.asarray(measured[1]) - base, ".", ms=2.5, color="0.45", label="measured")
        a.plot(x, exact.depth_mm - base, "-", lw=1.6, color="tab:blue", label="exact model")
        if paper is not None:
            a.plot(x, paper.depth_mm - base, "--", lw=1.2, color="tab:green", label="paper (Alg. III.1)")
        if hole_direction_deg is not None:
            if polar:
                a.plot([np.deg2rad(hole_direction_deg)] * 2, [0.0, hi - lo], ":", color="k")
            else:
                a.axvline(hole_direction_deg, ls=":", color="k", label="true hole direction")
        _mark_minima(a, exact, polar, base=base)
    ax.set_xlabel("rotation angle α [deg]")
    ax.set_ylabel("cap-centre depth c_z [mm]")
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    axp.set_title("polar: radius = depth above the deepest point [mm]", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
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
    _alpha_axis(ax)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


_PHASE_COLORS = {"approach": "#dddddd", "descend": "#c6dbef", "settle": "#9ecae1", "rotate": "#fdd0a2",
                 "locate": "#fdae6b", "straighten": "#d9f0a3", "advance": "#a1d99b", "insert": "#bcbddc",
                 "retract": "#fcbba1", "known-hole": "#c7e9c0"}


def _time_over_hole(res: Any, trace: dict[str, Any]) -> float | None:
    """When the turning rim passed the estimated hole direction (the profile's cusp), or None."""
    hd = getattr(res, "hole_direction_deg", None)
    phases = [ph for ph in getattr(res, "phases", []) if ph.name == "rotate"]
    if hd is None or not phases or not trace.get("azimuth_deg"):
        return None
    t = np.asarray(trace["time_s"], float)
    az = np.asarray(trace["azimuth_deg"], float)
    inside = (t >= phases[0].start_s) & (t <= (phases[0].end_s if np.isfinite(phases[0].end_s) else t[-1]))
    if inside.sum() < 2:
        return None
    turned = np.unwrap(np.radians(az[inside]))
    turned = np.degrees(turned - turned[0])
    want = (hd - az[inside][0]) % 360.0
    k = int(np.searchsorted(np.abs(turned), want))
    return float(t[inside][k]) if k < inside.sum() else None


def episode_figure(result: object, exact: DepthProfile | None = None,
                   paper: DepthProfile | None = None,
                   tube_radii_mm: tuple[float, float | None] | None = None,
                   title: str = "") -> Figure:
    """Profile (measured vs exact), force and height over time with phases, and the path from above.

    Args:
        result: an :class:`pegtube.control.EpisodeResult`.
        exact, paper: model profiles at the true offset, for comparison with the measured one.
        tube_radii_mm: (R1, R2) to draw the tube in the top view (R2 None: a plate).
    """
    res: object = result
    prof = getattr(res, "profile", {}) or {}
    trace = getattr(res, "trace", {}) or {}
    fig = plt.figure(figsize=(13, 9), layout="constrained")
    gs = fig.add_gridspec(3, 3, height_ratios=[1, 0.09, 1.0])
    ax_p = fig.add_subplot(gs[0, :2])
    ax_xy = fig.add_subplot(gs[0, 2])
    ax_t = fig.add_subplot(gs[2, :])
    ax_ph = fig.add_subplot(gs[1, :], sharex=ax_t)
    if prof.get("alpha_deg"):
        a = np.mod(np.asarray(prof["alpha_deg"]), 360.0)
        ax_p.plot(a, prof["depth_mm"], ".", ms=2.5, color="0.35", label="simulated robot (FK z)")
        if exact is not None:
            ax_p.plot(exact.alpha_deg, exact.depth_mm, "-", color="tab:blue", lw=1.4,
                      label="exact model, true offset")
        if paper is not None:
            ax_p.plot(paper.alpha_deg, paper.depth_mm, "--", color="tab:green", lw=1.1,
                      label="paper model (Alg. III.1)")
        hd = getattr(res, "hole_direction_deg", None)
        td = getattr(res, "true_hole_direction_deg", None)
        if hd is not None:
            ax_p.axvline(hd, color="crimson", lw=1.3, label=f"estimated hole {hd:.1f}°")
        if td is not None:
            ax_p.axvline(td, color="k", ls=":", lw=1.2, label=f"true hole {td:.1f}°")
        _alpha_axis(ax_p)
        ax_p.legend(fontsize=8, loc="best")
        ax_p.set_title("depth profile during the tilted rotation", fontsize=10)
    else:  # a strategy without a tilted rotation (spiral, touches): nothing to compare
        ax_p.set_axis_off()
        ax_p.text(0.5, 0.5, "no tilted rotation in this episode:\nno depth profile was recorded",
                  transform=ax_p.transAxes, ha="center", va="center", fontsize=11, color="0.35")
    # top view
    if tube_radii_mm is not None:
        t = np.linspace(0, 2 * np.pi, 361)
        for rad in (x for x in tube_radii_mm if x is not None):
            ax_xy.plot(rad * np.cos(t), rad * np.sin(t), "-", color="0.5", lw=1)
    if trace.get("x_mm"):
        ax_xy.plot(trace["x_mm"], trace["y_mm"], "-", color="tab:orange", lw=1.2, label="cap centre")
        ax_xy.plot(trace["x_mm"][0], trace["y_mm"][0], "o", color="tab:orange", ms=5, label="start")
        ax_xy.plot(trace["x_mm"][-1], trace["y_mm"][-1], "s", color="tab:red", ms=5, label="end")
    ax_xy.plot([0], [0], "+", color="k", ms=10)
    ax_xy.set_aspect("equal")
    ax_xy.set_xlabel("x [mm]")
    ax_xy.set_ylabel("y [mm]")
    ax_xy.set_title("path seen from above (tube axis +)", fontsize=10)
    ax_xy.grid(alpha=0.3)
    # time series, with the phases in their own strip above it
    ax_ph.set_yticks([])
    ax_ph.tick_params(axis="x", labelbottom=False, bottom=False)
    for sp in ax_ph.spines.values():
        sp.set_visible(False)
    if trace.get("time_s"):
        tt = np.asarray(trace["time_s"])
        ax_t.plot(tt, trace["fz_raw_n"], "-", color="0.65", lw=0.6, label="Fz raw")
        ax_t.plot(tt, trace["fz_filtered_n"], "-", color="tab:red", lw=1.1, label="Fz filtered (40 Hz)")
        ax_t.set_ylabel("vertical force [N]")
        ax_t.set_xlabel("robot time [s]")
        ax_z = ax_t.twinx()
        ax_z.plot(tt, trace["z_mm"], "-", color="tab:blue", lw=1.2, label="tool z (FK)")
        ax_z.set_ylabel("tool z [mm]", color="tab:blue")
        span = tt[-1] - tt[0] + 1e-9
        level = 0
        for ph in getattr(res, "phases", []):
            end = ph.end_s if np.isfinite(ph.end_s) else tt[-1]
            color = _PHASE_COLORS.get(ph.name, "#eeeeee")
            ax_t.axvspan(ph.start_s, end, color=color, alpha=0.5, lw=0)
            ax_ph.axvspan(ph.start_s, end, color=color, alpha=0.9, lw=0)
            if end - ph.start_s < 1e-3:
                continue  # a phase of no robot time (the locate of a simulated cell): no label
            # a label as wide as its phase sits in the middle; narrow ones are staggered
            narrow = (end - ph.start_s) < 0.012 * len(ph.name) * span
            y = (0.78, 0.22)[level % 2] if narrow else 0.5
            level = level + 1 if narrow else 0
            ax_ph.text(0.5 * (ph.start_s + end), y, ph.name, ha="center", va="center",
                       fontsize=7 if narrow else 8, clip_on=False)
        ax_ph.set_ylim(0, 1)
        t_edge = _time_over_hole(res, trace)
        if t_edge is not None:  # the force transient of the turn: explained where it happens
            ax_t.axvline(t_edge, color="crimson", lw=0.9, ls=":")
            ax_t.annotate("the rim crosses the hole's edge\n(the cusp): the force loop lags it",
                          (t_edge, 1.0), xycoords=("data", "axes fraction"), xytext=(6, -22),
                          textcoords="offset points", fontsize=7, color="crimson", va="top")
        handles = ax_t.get_legend_handles_labels()[0] + ax_z.get_legend_handles_labels()[0]
        ax_t.legend(handles, [str(h.get_label()) for h in handles], loc="upper center",
                    bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=8, frameon=False)
        ax_t.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig
