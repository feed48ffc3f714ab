"""A sweep's results directory, shared by every machine that computes its cells::

    RESULTS/cells/<key>.json   the cell's result: kind, key, params, inputs, result (written once)
    RESULTS/runs/<key>.json    how it was computed: seconds, host, via, attempts (may be redone)
    RESULTS/work/<key>/        the cell's scratch directory (the command's own files)
    RESULTS/logs/<key>.log     every attempt's command line, where it ran, and its output

A result file is written to a temporary name and linked into place, which fails when the name
exists: the first attempt to finish wins and a later one (a retried task whose first attempt
finished after all) overwrites nothing. A result file that does not parse, or names another
cell, is *corrupt*: it is moved aside (``.corrupt-<time>``) and the cell computed again.
"""
import json
import os
import socket
import time
from pathlib import Path


def result_path(results, key):
    return Path(results) / "cells" / f"{key}.json"


def read_result(results, cell):
    """("missing" | "ok" | "corrupt", the record or the reason)."""
    path = result_path(results, cell.key)
    try:
        text = path.read_text()
    except FileNotFoundError:
        return "missing", None
    try:
        record = json.loads(text)
    except ValueError as e:
        return "corrupt", f"{path}: not JSON ({e})"
    if not isinstance(record, dict) or "result" not in record:
        return "corrupt", f"{path}: no \"result\""
    for field, want in (("kind", cell.kind), ("key", cell.key), ("params", cell.params), ("inputs", cell.inputs)):
        if record.get(field) != want:
            return "corrupt", f"{path}: {field} is {record.get(field)!r}, expected {want!r}"
    return "ok", record


def set_aside(results, key):
    """Moves a corrupt result file out of the way; returns its new name."""
    path = result_path(results, key)
    aside = path.with_name(f"{path.name}.corrupt-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}")
    try:
        os.replace(path, aside)
    except FileNotFoundError:
        return None
    return aside


def write_result(results, cell, result):
    """Writes the cell's result unless one is there already; True when this call wrote it."""
    path = result_path(results, cell.key)
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {"kind": cell.kind, "key": cell.key, "params": cell.params, "inputs": cell.inputs, "result": result}
    tmp = path.with_name(f".{path.name}.{socket.gethostname()}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    try:
        os.link(tmp, path)
        return True
    except FileExistsError:
        return False
    finally:
        tmp.unlink(missing_ok=True)


def write_run(results, key, info):
    """Records how a cell was computed (replacing an earlier record)."""
    path = Path(results) / "runs" / f"{key}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)


def read_run(results, key):
    try:
        return json.loads((Path(results) / "runs" / f"{key}.json").read_text())
    except (OSError, ValueError):
        return None
