"""Experiment grids as cells, computed locally or on a Ray cluster, with the statistics the
field asks for (IQM and stratified bootstrap intervals)::

    python -m ddt.sweep sweeps/loop-cartpole.toml --via local --jobs 2
    python -m ddt.sweep sweeps/loop-cartpole.toml --via ray --address auto
    python -m ddt.sweep sweeps/loop-cartpole.toml --report-only

    import ddt.sweep
    grid = ddt.sweep.load("sweeps/loop-cartpole.toml")
    ddt.sweep.run(grid, via="local", jobs=2)
    print(ddt.sweep.write_report(grid))

A grid file ([`grid`]) names a kind of cell ([`kinds`]: ``loop``, ``label_simulate``,
``atari_rl``, ``reproduce``), the parameters every cell shares and the axes whose product makes the cells.
Each cell has a key (from its kind, parameters and input files' digests); its result is one
JSON file in the results directory ([`store`]), written once, so a finished cell is found and
skipped on every rerun wherever it ran. [`runners`] computes the rest in local processes or as
Ray tasks, [`report`] writes the tables and the figure. Ray is needed only for ``--via ray``;
the report needs rliable and matplotlib (both in the project's venv).
"""
from .grid import Cell, Grid, GridError, load
from .report import write_report
from .runners import SweepError, run

__all__ = ["Cell", "Grid", "GridError", "SweepError", "load", "run", "write_report"]
