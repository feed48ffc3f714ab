"""``python -m ddt.sweep GRID.toml --via local|ray``: computes a grid's unfinished cells and
writes its report (see ``ddt.sweep``)."""
import argparse
import sys

from .grid import GridError, load
from .report import write_report
from .runners import SweepError, default_ddt_train, run


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ddt.sweep", description=__doc__)
    p.add_argument("grid", help="the grid file (TOML)")
    p.add_argument("--via", choices=["local", "ray"], default="local",
                   help="local processes, or Ray tasks on the cluster at --address")
    p.add_argument("--jobs", type=int, default=1, help="with --via local: cells at a time")
    p.add_argument("--address", default="auto",
                   help="with --via ray: the cluster (auto: the one this machine is part of; HOST:6379)")
    p.add_argument("--ddt-train", default=None,
                   help="the ddt-train binary (default: $DDT_TRAIN, the release build of "
                        "$CARGO_TARGET_DIR, or ddt-train on PATH); the same path on every node")
    p.add_argument("--progress", choices=["auto", "bar", "lines", "json", "none"], default="auto")
    p.add_argument("--report", default=None, help="the report's directory (default RESULTS/report)")
    p.add_argument("--report-only", action="store_true", help="only write the report of the cells there are")
    p.add_argument("--list", action="store_true", help="print every cell's key and parameters and stop")
    a = p.parse_args(argv)
    try:
        grid = load(a.grid)
        if a.list:
            for c in grid.cells():
                print(c.key, c.label())
            return 0
        if not a.report_only:
            if a.jobs < 1:
                raise GridError(f"--jobs: expected at least 1, found {a.jobs}")
            cells, computed = run(grid, via=a.via, jobs=a.jobs, address=a.address,
                                  tools={"ddt_train": a.ddt_train or default_ddt_train()}, progress=a.progress)
            print(f"{len(cells)} cells in {grid.results}: {computed} computed now, "
                  f"{len(cells) - computed} finished before", file=sys.stderr)
        text = write_report(grid, a.report)
        if a.progress != "none":
            print(text)
        return 0
    except (GridError, SweepError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
