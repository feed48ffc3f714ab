"""``python -m ddt.sweep.reproduce``: the paper's report (``ddt-train reproduce``) from cells
computed anywhere. Its two halves (``--only cartpole`` and ``--only mnist``, every table's
training and RL cells) are a sweep's two cells, run in local processes or as Ray tasks; their
cells are then gathered into ``--out`` and ``ddt-train reproduce`` writes the report there from
them, recomputing nothing (it says which cells it loaded; a cell it had to compute is named and
the run fails). The tables equal a local run's byte for byte but for the timings::

    python -m ddt.sweep.reproduce --preset fast --out report --via ray --address auto
"""
import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

from . import load, run
from .grid import GridError
from .runners import SweepError, default_ddt_train

GRID = """kind = "reproduce"
results = "results"
[cell]
preset = "{preset}"
[axes]
only = ["cartpole", "mnist"]
"""


TIMINGS = "## Compute time per cell"


def without_timings(report):
    """The report's text up to its timings section, with every table column of seconds ("train
    s", "seconds") taken out: what must be the same bytes wherever the cells ran."""
    lines = report.split(TIMINGS)[0].split("\n")
    out, drop = [], None
    for k, line in enumerate(lines):
        if not line.startswith("|"):
            drop = None
            out.append(line)
            continue
        cells = line.split("|")
        if drop is None:
            nxt = lines[k + 1] if k + 1 < len(lines) else ""
            if nxt.startswith("|") and set(nxt.replace("|", "").strip()) <= set("-: "):
                drop = {i for i, c in enumerate(cells) if c.strip() in ("train s", "seconds", "s")}
            else:
                drop = set()
        out.append("|".join(c for i, c in enumerate(cells) if i not in drop))
    return "\n".join(out)


def gather(cells, results, out):
    """Copies every cell's files from the sweep's scratch directories into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    for c in cells:
        work = results / "work" / c.key
        for item in work.iterdir():
            if item.name == "report.md":
                continue
            target = out / item.name
            if item.is_dir():
                shutil.copytree(item, target, dirs_exist_ok=True)
            else:
                shutil.copy2(item, target)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ddt.sweep.reproduce", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", choices=["smoke", "fast", "paper"], default="fast")
    p.add_argument("--out", required=True, help="the report directory")
    p.add_argument("--via", choices=["local", "ray"], default="local")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--address", default="auto")
    p.add_argument("--cpus", type=int, default=1, help="CPUs per half")
    p.add_argument("--ddt-train", default=None)
    p.add_argument("--progress", choices=["auto", "bar", "lines", "json", "none"], default="auto")
    a = p.parse_args(argv)
    binary = a.ddt_train or default_ddt_train()
    out = Path(a.out).resolve()
    sweep_dir = out / "sweep"
    sweep_dir.mkdir(parents=True, exist_ok=True)
    grid_file = sweep_dir / "reproduce.toml"
    grid_file.write_text(GRID.format(preset=a.preset) + f"[run]\ncpus = {a.cpus}\n")
    try:
        grid = load(grid_file)
        cells, computed = run(grid, via=a.via, jobs=a.jobs, address=a.address,
                              tools={"ddt_train": binary}, progress=a.progress)
    except (GridError, SweepError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    gather(cells, grid.results, out)
    r = subprocess.run([binary, "reproduce", "--preset", a.preset, "--out", str(out)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stdout + r.stderr, file=sys.stderr)
        return 1
    ran = re.findall(r"\] (\S+): running", r.stdout + r.stderr)
    loaded = re.findall(r"\] (\S+): done earlier", r.stdout + r.stderr)
    if ran:
        print(f"error: the report computed {len(ran)} cell(s) the sweep did not: {', '.join(ran[:5])}",
              file=sys.stderr)
        return 1
    print(f"{out / 'report.md'}: written from {len(loaded)} cells computed by the sweep "
          f"({computed} of its {len(cells)} halves computed now, via {a.via})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
