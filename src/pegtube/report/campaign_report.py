"""Tables and figures of a campaign: success vs offset, time to insert, peak forces, per strategy."""

from __future__ import annotations

import base64
import html
import io
import itertools
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

STRATEGY_ORDER = ("depth", "spiral", "force", "particle")
COLORS = {"depth": "tab:blue", "spiral": "tab:orange", "force": "tab:green", "particle": "tab:purple"}


def _strategies(rows: list[dict[str, Any]]) -> list[str]:
    present = {r["strategy"] for r in rows}
    return [s for s in STRATEGY_ORDER if s in present] + sorted(present - set(STRATEGY_ORDER))


def _bins(rows: list[dict[str, Any]]) -> list[tuple[float, float]]:
    hi = max(float(r["offset_frac"]) for r in rows)
    edges = [0.0, 0.4, 0.8, 1.0, 1.2, 1.6]
    edges = [e for e in edges if e < hi] + [max(hi, 1e-9) + 1e-9]
    return list(itertools.pairwise(edges))


def summary_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One line per strategy: n, success rate, median / p95 robot time of successes, peak force."""
    out = []
    for s in _strategies(rows):
        rs = [r for r in rows if r["strategy"] == s]
        ok = [r for r in rs if r["success"] is True]
        t = np.array([r["robot_time_s"] for r in ok]) if ok else np.array([np.nan])
        f = np.array([r["peak_force_n"] for r in rs])
        true_f = np.array([float(r.get("peak_true_force_n", np.nan)) for r in rs], dtype=float)
        far = [r for r in ok if float(r["offset_mm"]) >= 5.0]
        tf = np.array([r["robot_time_s"] for r in far]) if far else np.array([np.nan])
        out.append({"strategy": s, "n": len(rs), "success_pct": 100.0 * len(ok) / max(len(rs), 1),
                    "time_median_s": float(np.median(t)), "time_p95_s": float(np.percentile(t, 95)),
                    "time_median_far_s": float(np.median(tf)),
                    "peak_force_median_n": float(np.median(f)), "peak_force_max_n": float(np.max(f)),
                    "true_force_max_n": float(np.nanmax(true_f)) if np.isfinite(true_f).any() else np.nan,
                    "false_success": sum(r.get("false_success") is True for r in rs)})
    return out


Bands = list[tuple[float, float]]


def success_by_offset(rows: list[dict[str, Any]]) -> tuple[Bands, dict[str, list[tuple[int, float]]]]:
    """Per strategy and offset band (fractions of r): (n, success %)."""
    bins = _bins(rows)
    table: dict[str, list[tuple[int, float]]] = {}
    for s in _strategies(rows):
        line = []
        for lo, hi in bins:
            rs = [r for r in rows if r["strategy"] == s and lo <= float(r["offset_frac"]) < hi]
            n_ok = sum(r["success"] is True for r in rs)
            line.append((len(rs), 100.0 * n_ok / len(rs) if rs else float("nan")))
        table[s] = line
    return bins, table


def _fault(r: dict[str, Any]) -> str:
    f = r.get("fault", "none")
    return "none" if f in ("", None) or (isinstance(f, float) and np.isnan(f)) else str(f)


def fault_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One line per fault class: inserted, safe aborts by reason, true force, false successes.

    A *safe abort* is a failed episode whose true force stayed within the budget (the force
    limit + 25 %). ``false_success`` counts episodes reported inserted with the peg not in the
    hole: it must be zero.
    """
    from pegtube.sim.faults import FAULT_CLASSES

    present = {_fault(r) for r in rows}
    order = [f for f in FAULT_CLASSES if f in present] + sorted(present - set(FAULT_CLASSES))
    out = []
    for f in order:
        rs = [r for r in rows if _fault(r) == f]
        true_f = np.array([float(r.get("peak_true_force_n", np.nan)) for r in rs], dtype=float)
        known = np.isfinite(true_f).any()
        reasons: dict[str, int] = {}
        for r in rs:
            if r["success"] is not True:
                k = str(r.get("fault_kind") or "") or str(r["outcome"]).split(":")[0]
                reasons[k] = reasons.get(k, 0) + 1
        out.append({"fault": f, "n": len(rs),
                    "inserted": sum(r["success"] is True for r in rs),
                    "aborted": sum(r["success"] is not True for r in rs),
                    "reasons": reasons,
                    "true_force_median_n": float(np.nanmedian(true_f)) if known else np.nan,
                    "true_force_max_n": float(np.nanmax(true_f)) if known else np.nan,
                    "false_success": sum(r.get("false_success") is True for r in rs)})
    return out


def _s(seconds: float) -> str:
    """A time for a table; '-' where there is none (no successful trial)."""
    return f"{seconds:.1f} s" if np.isfinite(seconds) else "-"


def _n(force_n: float) -> str:
    return f"{force_n:.1f} N" if np.isfinite(force_n) else "-"


def _edge(x: float) -> str:
    """A band edge as a fraction of r: 1.148 as 1.15, 1.0 as 1 (the same in the table and the axis)."""
    return f"{x:.2f}".rstrip("0").rstrip(".")


def markdown(rows: list[dict[str, Any]]) -> str:
    """The report's tables as Markdown."""
    if any(_fault(r) != "none" for r in rows):
        lines = ["| fault class | episodes | inserted | safe abort: reason (count) | peak true force "
                 "median / max | reported inserted but not inserted |", "|---|---|---|---|---|---|"]
        for t in fault_table(rows):
            why = ", ".join(f"{k} ({v})" for k, v in sorted(t["reasons"].items(), key=lambda kv: -kv[1]))
            lines.append(f"| {t['fault']} | {t['n']} | {t['inserted']} | {why or '-'} | "
                         f"{t['true_force_median_n']:.1f} / {t['true_force_max_n']:.1f} N | "
                         f"**{t['false_success']}** |")
        lines.append("")
        rows = [r for r in rows if _fault(r) == "none"] or rows
    else:
        lines = []
    lines += ["| strategy | trials | success | median time | p95 time | median time, offset >= 5 mm "
              "| peak force read median / max | true force max | reported inserted but not inserted |",
              "|---|---|---|---|---|---|---|---|---|"]
    for t in summary_table(rows):
        lines.append(f"| {t['strategy']} | {t['n']} | {t['success_pct']:.1f} % | {_s(t['time_median_s'])} "
                     f"| {_s(t['time_p95_s'])} | {_s(t['time_median_far_s'])} "
                     f"| {t['peak_force_median_n']:.1f} / {t['peak_force_max_n']:.1f} N "
                     f"| {_n(t['true_force_max_n'])} | **{t['false_success']}** |")
    bins, table = success_by_offset(rows)
    lines += ["", "| strategy | " + " | ".join(f"{_edge(lo)}-{_edge(hi)} r" for lo, hi in bins) + " |",
              "|---|" + "---|" * len(bins)]
    for s, line in table.items():
        lines.append(f"| {s} | " + " | ".join(f"{p:.0f} % (n={n})" if n else "-" for n, p in line) + " |")
    fails: dict[str, int] = {}
    for r in rows:
        if r["success"] is not True:
            why = str(r.get("fault_kind") or "") or str(r["outcome"]).split(":")[0]
            key = f"{r['strategy']}: {why}"
            fails[key] = fails.get(key, 0) + 1
    if fails:
        lines += ["", "| failures | count |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in sorted(fails.items())]
    return "\n".join(lines)


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a success rate k / n (95 % by default), as fractions."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


_MARKERS = {"depth": "o", "spiral": "s", "force": "^", "particle": "D"}


def _one_geometry(rows: list[dict[str, Any]]) -> tuple[float, float, float, float] | None:
    """(r, R1, R2, tilt) if every row has the same parts and tilt, else None."""
    keys = {(float(r["peg_radius_mm"]), float(r["inner_radius_mm"]), float(r["outer_radius_mm"]),
             float(r["tilt_deg"])) for r in rows}
    return next(iter(keys)) if len(keys) == 1 else None


def figures(rows: list[dict[str, Any]]) -> dict[str, Figure]:
    """success_vs_offset, time_to_insert, peak_force."""
    strategies = _strategies(rows)
    figs: dict[str, Figure] = {}
    bins, table = success_by_offset(rows)
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    mids = np.array([0.5 * (lo + hi) for lo, hi in bins])
    width = min(hi - lo for lo, hi in bins)
    dodge = np.linspace(-0.25, 0.25, len(strategies)) * width if len(strategies) > 1 else [0.0]
    for s, dx in zip(strategies, dodge, strict=True):
        ns = np.array([n for n, _ in table[s]])
        ks = np.array([round(n * p / 100.0) if n else 0 for n, p in table[s]])
        has = ns > 0
        p = np.where(has, 100.0 * ks / np.maximum(ns, 1), np.nan)  # nan: no trial, the line breaks
        ci = np.array([wilson_interval(int(k), int(n)) if n else (np.nan, np.nan)
                       for k, n in zip(ks, ns, strict=True)]) * 100.0
        err = np.clip(np.nan_to_num(np.vstack([p - ci[:, 0], ci[:, 1] - p])), 0.0, None)
        ax.errorbar(mids + dx, p, yerr=err, fmt=_MARKERS.get(s, "o") + "-", capsize=3,
                    color=COLORS.get(s), label=s, markersize=6, lw=1.2, alpha=0.9)
    for (lo, hi), m in zip(bins, mids, strict=True):
        n = max(table[s][bins.index((lo, hi))][0] for s in strategies)
        ax.annotate(f"n={n}", (m, 0.0), xycoords=("data", "axes fraction"), xytext=(0, 3),
                    textcoords="offset points", ha="center", fontsize=8, color="0.35")
    ticks = [lo for lo, _ in bins] + [bins[-1][1]]
    ax.set_xticks(ticks, [_edge(x) for x in ticks])
    ax.set_xlabel("start offset / peg radius (bands)")
    ax.set_ylabel("success [%] (95 % Wilson interval)")
    ax.set_ylim(-8, 105)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=9)
    ax.set_title("success rate vs start offset (n: trials per strategy and band)")
    fig.tight_layout()
    figs["success_vs_offset"] = fig
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for s in strategies:
        ok = [r for r in rows if r["strategy"] == s and r["success"] is True]
        ax.scatter([r["offset_mm"] for r in ok], [r["robot_time_s"] for r in ok], s=12,
                   marker=_MARKERS.get(s, "o"), color=COLORS.get(s), label=f"{s} (n={len(ok)} successes)",
                   alpha=0.7)
    geo = _one_geometry(rows)
    if geo is not None:
        from pegtube.geometry import Peg, Tube, safe_offset

        r, r1, r2, tilt = geo
        ax.axvline(r, color="0.3", ls="--", lw=1)
        ax.annotate("r", (r, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12),
                    textcoords="offset points", color="0.3")
        so = safe_offset(Peg(r), Tube(r1, r2), tilt).exact_mm
        if np.isfinite(so):
            ax.axvline(so, color="tab:red", ls=":", lw=1.2)
            ax.annotate("safe offset", (so, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -24),
                        textcoords="offset points", color="tab:red")
    ax.set_yscale("log")
    ax.set_xlabel("start offset [mm]")
    ax.set_ylabel("robot time to insertion [s]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=9)
    ax.set_title("time to insert (successful trials only)")
    fig.tight_layout()
    figs["time_to_insert"] = fig
    fig, ax = plt.subplots(figsize=(7, 4))
    data = [[r["peak_force_n"] for r in rows if r["strategy"] == s] for s in strategies]
    ax.boxplot(data, tick_labels=strategies)
    ax.set_ylabel("peak force [N]")
    ax.grid(alpha=0.3)
    ax.set_title("peak contact force per trial (as the controller read it)")
    fig.tight_layout()
    figs["peak_force"] = fig
    return figs


def parameters_table(spec: Any | None, n_rows: int) -> str:
    """The campaign's parameters as a Markdown table (spec fields, pegtube version, rows)."""
    from dataclasses import asdict

    import pegtube

    lines = ["| parameter | value |", "|---|---|", f"| pegtube | {pegtube.__version__} |",
             f"| rows used | {n_rows} |"]
    if spec is not None:
        for k, v in asdict(spec).items():
            if isinstance(v, list | tuple) and len(v) == 2 and all(isinstance(x, float) for x in v):
                v = f"{v[0]:g}" if v[0] == v[1] else f"{v[0]:g} to {v[1]:g}"
            elif isinstance(v, list | tuple):
                v = ", ".join(map(str, v))
            lines.append(f"| {k} | {v} |")
    return "\n".join(lines)


ENVIRONMENT_COLUMNS = ("date_utc", "started", "pegtube", "git_commit", "python", "numpy", "numba",
                       "mujoco", "dask", "cpu")


def environment_table(environments: list[dict[str, Any]]) -> str:
    """What the rows were made with, one line per start or resume, as a Markdown table."""
    if not environments:
        return "not recorded (a results file from before pegtube recorded it)"
    lines = ["| " + " | ".join(ENVIRONMENT_COLUMNS) + " |", "|" + "---|" * len(ENVIRONMENT_COLUMNS)]
    for e in environments:
        cells = [str(e.get(k, "")) for k in ENVIRONMENT_COLUMNS]
        cells[3] = cells[3][:12] + ("+dirty" if cells[3].endswith("+dirty") else "")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def made_line(environments: list[dict[str, Any]]) -> str:
    """When and with what the report was made, and the command that started the campaign."""
    import datetime

    import pegtube

    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    out = f"report made {now} by pegtube {pegtube.__version__}"
    first = next((e for e in environments if e.get("started") == "start"), None)
    if first is not None:
        out += f"\ncampaign started {first.get('date_utc', '?')}"
        if first.get("command"):
            out += f": {first['command']}"
    return out


def write_report(rows: list[dict[str, Any]], out_dir: str | Path | None = None,
                 html_path: str | Path | None = None, title: str = "pegtube campaign report",
                 spec: Any | None = None, problems: list[str] | None = None, source: str = "",
                 environments: list[dict[str, Any]] | None = None) -> str:
    """Write figures (PNG in ``out_dir``) and/or a self-contained HTML report; returns Markdown.

    ``spec`` (the stored CampaignSpec), ``problems`` (the lines the reader skipped) and
    ``environments`` (what the rows were made with) are part of the report: a report on a file
    with skipped rows says so at the top.
    """
    md = markdown(rows)
    params = parameters_table(spec, len(rows))
    env = environment_table(environments or [])
    warn = ""
    if problems:
        shown = problems[:20]
        more = f"\n* ... and {len(problems) - 20} more" if len(problems) > 20 else ""
        warn = (f"**{len(problems)} line(s) of the results file were not used:**\n\n"
                + "\n".join(f"* {p}" for p in shown) + more + "\n\n")
    made = made_line(environments or [])
    full_md = (f"# {title}\n\n{('source: ' + source + chr(10) + chr(10)) if source else ''}{made}\n\n"
               f"{warn}{md}\n\n## Parameters\n\n{params}\n\n## Environment\n\n{env}\n")
    figs = figures(rows)
    pngs: dict[str, bytes] = {}
    for name, fig in figs.items():
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        pngs[name] = buf.getvalue()
    if out_dir is not None:
        d = Path(out_dir)
        d.mkdir(parents=True, exist_ok=True)
        for name, data in pngs.items():
            (d / f"{name}.png").write_bytes(data)
        (d / "report.md").write_text(full_md)
    if html_path is not None:
        from pegtube._io import atomic_write_text

        body = [f"<h1>{html.escape(title)}</h1>"]
        if source:
            body.append(f"<p>source: <code>{html.escape(source)}</code></p>")
        body.append(f"<p>{html.escape(made).replace(chr(10), '<br>')}</p>")
        if problems:
            body.append(f"<p style='color:#b00'><b>{len(problems)} line(s) of the results file were not "
                        "used:</b></p><ul>" + "".join(f"<li>{html.escape(p)}</li>" for p in problems[:20])
                        + ("<li>...</li>" if len(problems) > 20 else "") + "</ul>")
        body.append(_md_tables_to_html(md))
        for name, data in pngs.items():
            body.append(f'<h2>{html.escape(name.replace("_", " "))}</h2><img src="data:image/png;base64,'
                        f'{base64.b64encode(data).decode()}"/>')
        body.append("<h2>parameters</h2>" + _md_tables_to_html(params))
        body.append("<h2>environment</h2>" + (_md_tables_to_html(env) if env.startswith("|")
                                               else f"<p>{html.escape(env)}</p>"))
        atomic_write_text(html_path, "<!doctype html><html><head><meta charset='utf-8'><title>"
                          f"{html.escape(title)}</title><style>body{{font-family:sans-serif;margin:2em}}"
                          "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
                          "padding:3px 8px}</style></head><body>" + "\n".join(body) + "</body></html>")
    return full_md


def _md_tables_to_html(md: str) -> str:
    out, in_table = [], False
    for line in md.splitlines():
        if line.startswith("|") and set(line.replace("|", "").strip()) <= set("-"):
            continue
        if line.startswith("|"):
            cells = [html.escape(c.strip()) for c in line.strip("|").split("|")]
            if not in_table:
                out.append("<table><tr>" + "".join(f"<th>{c}</th>" for c in cells) + "</tr>")
                in_table = True
            else:
                out.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        else:
            if in_table:
                out.append("</table>")
                in_table = False
    if in_table:
        out.append("</table>")
    return "\n".join(out)
