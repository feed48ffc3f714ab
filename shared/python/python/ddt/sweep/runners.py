"""Running a grid's cells that are not finished: in local processes (``--jobs N`` at a time) or
as Ray tasks (Ray core: one ``@ray.remote`` task per cell with the grid's ``cpus`` and
``max_retries``; a task whose worker or node died is run again, and the results directory
keeps the first result written). Either way every result lands in the grid's results
directory, which every node must see at the same path (a shared file system)."""
import os
import socket
import sys
from concurrent.futures import ThreadPoolExecutor, as_completed

from . import store
from .compute import CellFailed, compute
from .progress import Progress


class SweepError(RuntimeError):
    """A sweep that cannot run (no Ray cluster at the address, cells that failed)."""


def pending(grid, cells, note):
    """The cells to compute: those without a result; a corrupt result is set aside and said."""
    todo = []
    for cell in cells:
        status, detail = store.read_result(grid.results, cell)
        if status == "ok":
            continue
        if status == "corrupt":
            aside = store.set_aside(grid.results, cell.key)
            note(f"cell {cell.key} ({cell.label()}): its result file is corrupt ({detail}); moved to "
                 f"{aside and aside.name}, computing it again")
        todo.append(cell)
    return todo


def run_local(grid, todo, tools, jobs, progress):
    errors = []
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(compute, c.to_dict(), str(grid.results), tools, grid.cpus, "local"): c for c in todo}
        for f in as_completed(futures):
            cell = futures[f]
            try:
                progress.cell(cell, f.result())
            except CellFailed as e:
                errors.append(e)
                progress.cell(cell, None, e)
    return errors


def connect_ray(address):
    """Joins the Ray cluster at ``address`` (``auto``: the one this machine runs); a clear error
    when there is none."""
    start = ("start one with `ray start --head` (and `ray start --address HEAD:6379` on the other "
             "machines), or run --via local")
    if address != "auto":
        host, _, port = address.rpartition(":")
        if not host or not port.isdigit():
            raise SweepError(f"--address: expected auto or HOST:PORT (the head's GCS port, 6379 by default), "
                             f"found {address!r}")
        try:
            socket.create_connection((host.strip("[]"), int(port)), timeout=5).close()
        except OSError as e:
            raise SweepError(f"no Ray cluster at --address {address}: nothing answers there "
                             f"({e.strerror or e}); {start}") from None
    import ray

    try:
        ray.init(address=address, logging_level="ERROR", log_to_driver=False)
    except Exception as e:  # Ray raises ConnectionError, RuntimeError or its own AuthenticationError
        raise SweepError(f"cannot join the Ray cluster at --address {address}: {e}"
                         + ("" if address != "auto" else f"; {start}")) from None
    return ray


def run_ray(grid, todo, tools, address, progress):
    ray = connect_ray(address)
    try:
        nodes = [n for n in ray.nodes() if n["Alive"]]
        progress.note(f"Ray: {len(nodes)} node(s) alive, {ray.cluster_resources().get('CPU', 0):.0f} CPUs; "
                      f"{len(todo)} cells as tasks of {grid.cpus} CPU(s), up to {grid.max_retries} retries each")
        task = ray.remote(num_cpus=grid.cpus, max_retries=grid.max_retries, retry_exceptions=False)(compute)
        refs = {task.remote(c.to_dict(), str(grid.results), tools, grid.cpus, "ray"): c for c in todo}
        errors = []
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                cell = refs.pop(ref)
                try:
                    progress.cell(cell, ray.get(ref))
                except ray.exceptions.RayTaskError as e:
                    err = e.as_instanceof_cause() if isinstance(e.cause, CellFailed) else e
                    errors.append(err)
                    progress.cell(cell, None, err)
                except ray.exceptions.RayError as e:  # retries spent: the node kept dying
                    errors.append(e)
                    progress.cell(cell, None, e)
        return errors
    finally:
        ray.shutdown()


def run(grid, via="local", jobs=1, address="auto", tools=None, progress="auto"):
    """Computes the grid's unfinished cells; returns (cells, computed now). Raises
    :class:`SweepError` naming every failed cell."""
    tools = dict(tools or {})
    tools.setdefault("python", sys.executable)
    tools.setdefault("base", str(grid.path.parent.resolve()))
    cells = grid.cells()
    grid.results.mkdir(parents=True, exist_ok=True)
    bar = Progress(len(cells), progress)
    todo = pending(grid, cells, bar.note)
    bar.done = len(cells) - len(todo)
    if todo:
        bar.note(f"{len(cells)} cells, {bar.done} finished before, {len(todo)} to compute via {via}")
        if via == "local":
            errors = run_local(grid, todo, tools, max(1, jobs), bar)
        elif via == "ray":
            errors = run_ray(grid, todo, tools, address, bar)
        else:
            raise SweepError(f"--via: expected local or ray, found {via!r}")
    else:
        errors = []
    bar.close()
    if errors:
        raise SweepError(f"{len(errors)} of {len(todo)} cells failed:\n" + "\n".join(str(e) for e in errors))
    return cells, len(todo)


def default_ddt_train():
    """$DDT_TRAIN, else the release build of the shared target dir, else `ddt-train` on PATH."""
    if os.environ.get("DDT_TRAIN"):
        return os.environ["DDT_TRAIN"]
    target = os.environ.get("CARGO_TARGET_DIR")
    if target and os.path.isfile(os.path.join(target, "release", "ddt-train")):
        return os.path.join(target, "release", "ddt-train")
    import shutil

    return shutil.which("ddt-train") or "ddt-train"
