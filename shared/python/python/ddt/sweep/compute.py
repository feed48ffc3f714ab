"""One cell computed: the command in the cell's scratch directory, its result kept. The same
function runs in a local job and in a Ray task, on whichever machine."""
import ctypes
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

from . import store
from .grid import Cell
from .kinds import KINDS


class CellFailed(RuntimeError):
    """A cell's command failed: the message names the cell, the command and its log."""


def _die_with_parent():
    # The command dies with the process that started it (a killed Ray worker, a killed sweep):
    # no orphan goes on writing into a scratch directory a retry is using.
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def compute(cell_dict, results, tools, cpus, via):
    """Computes the cell (unless its result exists); returns what happened, for the progress."""
    cell = Cell.from_dict(cell_dict)
    kind = KINDS[cell.kind]
    # Beside the scratch directory, which a new attempt empties: every attempt's header stays.
    log = Path(results) / "logs" / f"{cell.key}.log"
    where = socket.gethostname()
    if via == "ray":
        import ray

        where += f", Ray node {ray.get_runtime_context().get_node_id()}"
    status, _ = store.read_result(results, cell)
    if status == "ok":
        if log.exists():  # a retry after its first attempt wrote the result (a node killed late)
            with open(log, "ab") as out:
                out.write(f"\n# attempt on {where}, via {via}: the result was there already\n".encode())
        return {"key": cell.key, "status": "done before", "seconds": 0.0}
    work = Path(results) / "work" / cell.key
    if not kind.resume(cell, work):
        shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True, exist_ok=True)
    argv = kind.argv(cell, work, tools, cpus)
    env = dict(os.environ, DDT_THREADS=str(cpus))
    log.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    with open(log, "ab") as out:
        out.write(f"\n$ {' '.join(argv)}   # attempt on {where}, via {via}\n".encode())
        out.flush()
        rc = subprocess.run(argv, cwd=tools.get("base"), env=env, stdout=out, stderr=subprocess.STDOUT,
                            preexec_fn=_die_with_parent).returncode
    seconds = time.time() - t0
    if rc != 0:
        tail = log.read_text(errors="replace").strip().splitlines()[-5:]
        raise CellFailed(f"cell {cell.key} ({cell.label()}): `{' '.join(argv)}` exited with {rc}; "
                         f"its log is {log}:\n  " + "\n  ".join(tail))
    try:
        result = kind.collect(cell, work)
    except (OSError, ValueError, KeyError) as e:
        raise CellFailed(f"cell {cell.key} ({cell.label()}): its command ran but its output cannot be read "
                         f"({e}); its log is {log}") from None
    wrote = store.write_result(results, cell, result)
    previous = store.read_run(results, cell.key) or {}
    store.write_run(results, cell.key, {"seconds": seconds, "host": socket.gethostname(), "via": via,
                                        "cpus": cpus, "attempts": previous.get("attempts", 0) + 1,
                                        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
    return {"key": cell.key, "status": "computed" if wrote else "computed; an earlier attempt's result kept",
            "seconds": seconds}
