"""``python -m ddt.sweep.bench``: the same 8-cell grid (CartPole label simulation, 2 strategies x
4 seeds, the paper's tree settings) computed four ways on this machine, each into a fresh
results directory: local processes one at a time and two at a time, and Ray tasks on a local
cluster of one node and of two nodes (one CPU each; the cluster's start is not counted). Prints
the wall time of each, the speedup of two Ray nodes over one, and Ray's overhead per cell
against the local runner at the same parallelism; every way's results are checked to be the
same bytes."""
import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import load, run
from .local_cluster import LocalCluster
from .runners import default_ddt_train

GRID = """kind = "label_simulate"
results = "{results}"
[cell]
data = "{data}"
budgets = {budgets}
preset = "paper"
[axes]
strategy = ["random", "uncertain"]
seed = {{ range = [0, 4] }}
"""


def timed(tmp, name, data, budgets, tools, **how):
    path = Path(tmp) / f"{name}.toml"
    path.write_text(GRID.format(results=f"results-{name}", data=data, budgets=budgets))
    grid = load(path)
    t0 = time.perf_counter()
    cells, computed = run(grid, tools=tools, progress="none", **how)
    seconds = time.perf_counter() - t0
    assert computed == len(cells) == 8
    files = {c.key: (grid.results / "cells" / f"{c.key}.json").read_bytes() for c in cells}
    return seconds, files


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ddt.sweep.bench", description=__doc__)
    p.add_argument("--ddt-train", default=None)
    p.add_argument("--budgets", default="10,20,50,100,200", help="label budgets of each cell")
    p.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    a = p.parse_args(argv)
    tools = {"ddt_train": a.ddt_train or default_ddt_train()}
    budgets = [int(b) for b in a.budgets.split(",")]
    with tempfile.TemporaryDirectory(prefix="ddt-sweep-bench-") as tmp:
        data = Path(tmp) / "cartpole.safetensors"
        subprocess.run([tools["ddt_train"], "data", "create", "cartpole", "--preset", "fast", "--out", str(data)],
                       check=True, capture_output=True)
        rows = {}
        rows["local, 1 job"] = timed(tmp, "local1", data, budgets, tools, via="local", jobs=1)
        rows["local, 2 jobs"] = timed(tmp, "local2", data, budgets, tools, via="local", jobs=2)
        for nodes in (1, 2):
            with LocalCluster(nodes=nodes, cpus=1) as c:
                rows[f"Ray, {nodes} node(s)"] = timed(tmp, f"ray{nodes}", data, budgets, tools,
                                                      via="ray", address=c.address)
    reference = rows["local, 1 job"][1]
    same = all(files == reference for _, files in rows.values())
    t = {k: v[0] for k, v in rows.items()}
    out = {"cells": 8, "budgets": budgets, "binary": tools["ddt_train"], "seconds": t,
           "speedup_2_nodes_over_1": t["Ray, 1 node(s)"] / t["Ray, 2 node(s)"],
           "ray_overhead_per_cell_1_cpu": (t["Ray, 1 node(s)"] - t["local, 1 job"]) / 8,
           "ray_overhead_per_cell_2_cpus": (t["Ray, 2 node(s)"] - t["local, 2 jobs"]) / 8,
           "results_identical": same}
    if a.json:
        print(json.dumps(out))
    else:
        print(f"8 cells of `ddt-train label simulate` (budgets {a.budgets}, paper tree settings), wall time:")
        for k, v in t.items():
            print(f"  {k:<16} {v:7.2f} s  ({v / 8:.2f} s a cell)")
        print(f"Ray, 2 nodes over 1: {out['speedup_2_nodes_over_1']:.2f}x; Ray's overhead per cell beside the "
              f"local runner: {out['ray_overhead_per_cell_1_cpu']:+.3f} s (1 CPU), "
              f"{out['ray_overhead_per_cell_2_cpus']:+.3f} s (2 CPUs); results identical: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
