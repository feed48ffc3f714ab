"""A sweep's report: per group (every axis but ``seed``) and x (the kind's: label budgets), the
mean, the IQM and its 95% stratified bootstrap interval over the seeds; a Markdown table per
metric, ``summary.json`` with every number, and a figure (IQM lines with their intervals as
bands, a panel per value of ``report.panels``, a line per value of ``report.lines``)."""
import json
from collections import defaultdict
from pathlib import Path

from . import store
from .kinds import KINDS
from .stats import RESAMPLES, interval


def _group_name(cell, axes):
    return " ".join(f"{a}={cell.params[a]}" for a in axes) or "all"


def gather(grid):
    """{metric: {group: {x: [values over seeds]}}}, the group axes, and the cells missing."""
    kind = KINDS[grid.kind]
    axes = [a for a in grid.axes if a != "seed"]
    data = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    missing, seconds = [], []
    for cell in grid.cells():
        status, record = store.read_result(grid.results, cell)
        if status != "ok":
            missing.append(cell)
            continue
        run = store.read_run(grid.results, cell.key)
        if run:
            seconds.append(run["seconds"])
        for metric in kind.metrics:
            for x, v in kind.rows(record["result"], metric).items():
                data[metric][_group_name(cell, axes)][x].append(v)
    return data, axes, missing, seconds


def write_report(grid, out=None, reps=RESAMPLES):
    """Writes README.md, summary.json and report.png to ``out`` (default RESULTS/report); returns
    the Markdown."""
    kind = KINDS[grid.kind]
    out = Path(out) if out else grid.results / "report"
    out.mkdir(parents=True, exist_ok=True)
    data, axes, missing, seconds = gather(grid)
    metrics = [m for m in ([grid.report["metric"]] if "metric" in grid.report else kind.metrics) if m in data]
    summary = {"grid": grid.path.name, "kind": grid.kind, "cells": len(grid.cells()), "missing": len(missing),
               "resamples": reps, "method": "IQM, 95% stratified bootstrap (rliable, percentile)", "metrics": {}}
    lines = [f"# Sweep `{grid.path.name}` ({grid.kind})", "",
             f"{summary['cells']} cells ({' x '.join(f'{len(v)} {k}' for k, v in grid.axes.items())})"
             + (f", {len(missing)} not computed yet" if missing else "")
             + (f"; compute time {sum(seconds) / 60:.1f} min in all, {sum(seconds) / len(seconds):.1f} s a cell"
                if seconds else "") + ".", "",
             "Per group and column: mean · IQM [95% interval] over the seeds (the interquartile mean "
             f"and its stratified bootstrap interval, {reps} resamples, rliable's method).", ""]
    for metric in metrics:
        groups = data[metric]
        xs = sorted({x for g in groups.values() for x in g}, key=lambda v: (isinstance(v, str), v))
        table = summary["metrics"][metric] = {}
        head = kind.x or "result"
        lines += [f"## {metric}", "", f"| {' | '.join(axes) or 'group'} | n | "
                  + " | ".join(f"{x} {head}" if kind.x else str(x) for x in xs) + " |",
                  "|" + "---|" * (max(len(axes), 1) + 1 + len(xs))]
        for name, by_x in groups.items():
            row = table[name] = {}
            cols = []
            for x in xs:
                est = interval(by_x.get(x, []), reps=reps)
                row[str(x)] = None if est is None else dict(zip(("mean", "iqm", "low", "high"), est),
                                                            n=len(by_x[x]))
                cols.append("-" if est is None else f"{est[0]:.3g} · {est[1]:.3g} [{est[2]:.3g}, {est[3]:.3g}]")
            n = max((len(v) for v in by_x.values()), default=0)
            vals = name.split(" ") if axes else ["all"]
            lines.append(f"| {' | '.join(v.split('=', 1)[-1] for v in vals)} | {n} | " + " | ".join(cols) + " |")
        lines.append("")
    if kind.x and metrics:
        figure(grid, summary, metrics[0], out / "report.png")
        lines += [f"![{metrics[0]} against {kind.x}](report.png)", ""]
    text = "\n".join(lines)
    (out / "README.md").write_text(text)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return text


def figure(grid, summary, metric, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels_axis, lines_axis = grid.report.get("panels"), grid.report.get("lines")
    panels = grid.axes[panels_axis] if panels_axis else [None]
    cols = min(3, len(panels))
    rows = -(-len(panels) // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False, sharey=True)
    table = summary["metrics"][metric]
    for k, panel in enumerate(panels):
        ax = axs[k // cols][k % cols]
        for name, row in table.items():
            params = dict(p.split("=", 1) for p in name.split(" ") if "=" in p)
            if panel is not None and params.get(panels_axis) != str(panel):
                continue
            pts = sorted((float(x), v) for x, v in row.items() if v is not None)
            if not pts:
                continue
            x = [p[0] for p in pts]
            label = params.get(lines_axis, name) if lines_axis else name
            ax.plot(x, [p[1]["iqm"] for p in pts], marker="o", label=label)
            ax.fill_between(x, [p[1]["low"] for p in pts], [p[1]["high"] for p in pts], alpha=0.2)
        ax.set_title(f"{panels_axis}={panel}" if panel is not None else grid.path.stem, fontsize=10)
        ax.set_xlabel(KINDS[grid.kind].x)
        ax.set_xscale("log")
        ticks = sorted({float(x) for row in table.values() for x, v in row.items() if v is not None})
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.minorticks_off()
        ax.grid(alpha=0.3)
        if k % cols == 0:
            ax.set_ylabel(f"{metric} (IQM, 95% CI)")
        ax.legend(fontsize=8)
    for k in range(len(panels), rows * cols):
        axs[k // cols][k % cols].axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
