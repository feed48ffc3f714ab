"""A sweep's grid file (TOML): which kind of cell, the parameters every cell shares, the axes
whose product makes the cells, how to run them and how to report them::

    kind = "loop"                        # loop | label_simulate | atari_rl | reproduce
    results = "runs/sweeps/loop-cartpole"
    [cell]                               # every cell's parameters
    pool_seed = 1
    budgets = [25, 50, 100, 200]
    [axes]                               # one cell per combination, in this order
    teacher = ["oracle", "mistake"]
    query = ["random", "disagreement"]
    seed = { range = [0, 10] }           # 0 .. 9
    [run]
    cpus = 1                             # per cell (Ray's num_cpus, the cell's DDT_THREADS)
    max_retries = 3                      # Ray: a cell whose node died is run again
    [report]
    x = "labels"                         # optional: the kind's default
    panels = "teacher"                   # optional: one panel per value
    lines = "query"                      # optional: one line per value

Every mistake is a :class:`GridError` naming the file, the key, what was expected and what was
found. A path parameter is relative to the grid file; its content's SHA-256 is part of each
cell's key (the path as written is too, so the key is the same on every machine), and a
changed input is a new cell. ``results`` is relative to the grid file as well.
"""
import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .kinds import KINDS, PATH

TOP = {"kind", "results", "cell", "axes", "run", "report"}
RUN = {"cpus": int, "max_retries": int}
REPORT = {"x", "panels", "lines", "metric"}


class GridError(ValueError):
    """A grid that cannot be run: the message names the file, the key, expected and found."""


@dataclass(frozen=True)
class Cell:
    """One cell: its kind, every parameter as the grid writes it (defaults filled in), its key,
    the input files' digests, the axes' names and the path parameters resolved."""

    kind: str
    params: dict
    key: str
    inputs: dict = field(default_factory=dict)
    axes: tuple = ()
    paths: dict = field(default_factory=dict)

    def label(self):
        """``teacher=oracle query=random seed=3``: the parameters an axis sets."""
        return " ".join(f"{k}={self.params[k]}" for k in self.axes)

    def to_dict(self):
        """As plain data (what a Ray task receives)."""
        return {"kind": self.kind, "params": self.params, "key": self.key, "inputs": self.inputs,
                "axes": list(self.axes), "paths": self.paths}

    @staticmethod
    def from_dict(d):
        return Cell(d["kind"], d["params"], d["key"], d["inputs"], tuple(d["axes"]), d["paths"])


@dataclass
class Grid:
    """A parsed grid file."""

    path: Path
    kind: str
    results: Path
    fixed: dict
    axes: dict
    cpus: int = 1
    max_retries: int = 3
    report: dict = field(default_factory=dict)

    def cells(self):
        """Every cell, in the axes' order (the last axis fastest)."""
        kind = KINDS[self.kind]
        names = list(self.axes)
        out = []
        for combo in itertools.product(*(self.axes[n] for n in names)):
            params = dict(kind.defaults)
            params.update(self.fixed)
            params.update(zip(names, combo))
            params = {k: params[k] for k in sorted(params)}
            inputs, paths = {}, {}
            for name, value in params.items():
                if kind.params[name] is PATH:
                    paths[name] = str((self.path.parent / value).resolve())
                    inputs[name] = file_digest(self.path, name, Path(paths[name]))
            out.append(Cell(self.kind, params, cell_key(self.kind, params, inputs), inputs,
                            tuple(names), paths))
        return out


def file_digest(grid, name, path):
    """The SHA-256 of the file a path parameter names."""
    try:
        return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as e:
        raise GridError(f"{grid}: cell parameter {name!r}: expected a readable file, found {path} ({e.strerror})") from None


def cell_key(kind, params, inputs):
    """16 hex digits of the SHA-256 of the kind, the parameters and the input files' digests."""
    text = json.dumps({"kind": kind, "params": params, "inputs": inputs}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _axis(path, name, value):
    if isinstance(value, dict):
        if set(value) != {"range"} or not (isinstance(value["range"], list) and len(value["range"]) == 2
                                           and all(isinstance(v, int) for v in value["range"])):
            raise GridError(f"{path}: axes.{name}: expected a list of values or {{ range = [FIRST, END] }}, found {value!r}")
        value = list(range(*value["range"]))
    if not isinstance(value, list):
        raise GridError(f"{path}: axes.{name}: expected a list of values, found {value!r}")
    if not value:
        raise GridError(f"{path}: axes.{name}: expected at least one value, found an empty axis")
    if len(set(map(repr, value))) != len(value):
        raise GridError(f"{path}: axes.{name}: expected distinct values, found {value!r}")
    return value


def _check_param(path, where, kind, name, value):
    spec = kind.params.get(name)
    if spec is None:
        known = ", ".join(sorted(kind.params))
        raise GridError(f"{path}: {where}: unknown parameter {name!r} for kind {kind.name!r} (known: {known})")
    ok = (isinstance(value, str) if spec is PATH else
          isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
          if spec == "ints" else
          value in spec if isinstance(spec, tuple) else
          isinstance(value, spec) and not (spec is int and isinstance(value, bool)))
    if not ok:
        want = ("a file path" if spec is PATH else "a list of whole numbers" if spec == "ints" else
                "one of " + ", ".join(map(repr, spec)) if isinstance(spec, tuple) else
                {int: "a whole number", str: "a string", float: "a number"}.get(spec, str(spec)))
        raise GridError(f"{path}: {where}: expected {want}, found {value!r}")


def load(path):
    """Reads and checks the grid file at ``path``."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as e:
        raise GridError(f"{path}: cannot read it ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise GridError(f"{path}: not TOML: {e}") from None
    unknown = set(data) - TOP
    if unknown:
        raise GridError(f"{path}: unknown key {sorted(unknown)[0]!r} (known: {', '.join(sorted(TOP))})")
    kind_name = data.get("kind")
    if kind_name not in KINDS:
        raise GridError(f"{path}: kind: expected one of {', '.join(sorted(KINDS))}, found {kind_name!r}")
    kind = KINDS[kind_name]
    if not isinstance(data.get("results"), str):
        raise GridError(f"{path}: results: expected the results directory (a string), found {data.get('results')!r}")
    fixed = dict(data.get("cell", {}))
    axes = {n: _axis(path, n, v) for n, v in dict(data.get("axes", {})).items()}
    if not axes:
        raise GridError(f"{path}: axes: expected at least one axis, found none")
    for name, value in fixed.items():
        _check_param(path, f"cell.{name}", kind, name, value)
        if name in axes:
            raise GridError(f"{path}: cell.{name}: expected a parameter set once, found it in [axes] too")
    for name, values in axes.items():
        for v in values:
            _check_param(path, f"axes.{name}", kind, name, v)
    missing = [n for n in kind.params if n not in kind.defaults and n not in fixed and n not in axes]
    if missing:
        raise GridError(f"{path}: expected a value for {missing[0]!r} (in [cell] or [axes]), found none")
    run = dict(data.get("run", {}))
    for name, value in run.items():
        if name not in RUN:
            raise GridError(f"{path}: run.{name}: unknown (known: {', '.join(sorted(RUN))})")
        if not isinstance(value, int) or isinstance(value, bool) or value < (1 if name == "cpus" else 0):
            raise GridError(f"{path}: run.{name}: expected a whole number >= {1 if name == 'cpus' else 0}, found {value!r}")
    report = dict(data.get("report", {}))
    for name, value in report.items():
        if name not in REPORT:
            raise GridError(f"{path}: report.{name}: unknown (known: {', '.join(sorted(REPORT))})")
        if name in ("panels", "lines") and value not in axes:
            raise GridError(f"{path}: report.{name}: expected an axis ({', '.join(axes)}), found {value!r}")
    return Grid(path=path, kind=kind_name, results=(path.parent / data["results"]).resolve(), fixed=fixed, axes=axes,
                cpus=run.get("cpus", kind.cpus), max_retries=run.get("max_retries", 3), report=report)
