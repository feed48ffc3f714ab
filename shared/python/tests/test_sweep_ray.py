"""``ddt.sweep`` on a real Ray cluster on this machine: a head and a second node (``ray start``,
one CPU each, a temporary directory, every node on a loopback address as ``ray.nodes()`` says,
and every connection of a Ray process to a loopback address), an 8-cell CartPole
label-simulation grid sent as Ray tasks, the second node's raylet killed with SIGKILL while it
computes a cell. Then every cell is in the results exactly once and equals, byte for byte, the
same grid computed by a local serial run. And the paper's report from its two halves computed
as Ray tasks: its tables are a local run's bytes."""
import ipaddress
import subprocess
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
psutil = pytest.importorskip("psutil")

from ddt import sweep  # noqa: E402
from ddt.sweep.local_cluster import LocalCluster  # noqa: E402

GRID = """kind = "label_simulate"
results = "{results}"
[cell]
data = "{data}"
budgets = [10, 20, 50]
preset = "paper"
[axes]
strategy = ["random", "uncertain"]
seed = {{ range = [0, 4] }}
"""


def loopback(ip):
    return ipaddress.ip_address(ip.split("%")[0]).is_loopback or ip.startswith("::ffff:127.")


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(nodes=2, cpus=1) as c:
        yield c


@pytest.fixture(scope="module")
def cartpole(tmp_path_factory, ddt_train):
    d = tmp_path_factory.mktemp("ray-data")
    subprocess.run([ddt_train, "data", "create", "cartpole", "--preset", "fast", "--out",
                    str(d / "cartpole.safetensors")], check=True, capture_output=True)
    return d / "cartpole.safetensors"


def test_the_cluster_is_two_nodes_on_the_loopback_address(cluster):
    nodes = cluster.alive()
    assert len(nodes) == 2 and sum(n["cpus"] for n in nodes) == 2
    assert all(loopback(n["ip"]) for n in nodes), nodes
    ray_pids = {p.pid for p in psutil.process_iter(["name", "cmdline"])
                if "raylet" in (p.info["name"] or "") or "gcs_server" in (p.info["name"] or "")}
    remote = [c.raddr for c in psutil.net_connections("tcp")
              if c.pid in ray_pids and c.raddr and not loopback(c.raddr.ip)]
    assert not remote, f"Ray connections off the loopback network: {remote}"


def test_the_papers_report_from_cells_computed_on_the_cluster_equals_a_local_runs(tmp_path, cluster, ddt_train):
    """`python -m ddt.sweep.reproduce --via ray` (the smoke preset): its report, but for the
    timings (the timings section and the tables' "train s" columns), is a local `ddt-train
    reproduce`'s bytes."""
    import os
    import sys

    local, remote = tmp_path / "local", tmp_path / "ray"
    subprocess.run([ddt_train, "reproduce", "--preset", "smoke", "--out", str(local)], check=True,
                   capture_output=True)
    r = subprocess.run([sys.executable, "-m", "ddt.sweep.reproduce", "--preset", "smoke", "--out", str(remote),
                        "--via", "ray", "--address", cluster.address, "--ddt-train", ddt_train,
                        "--progress", "lines"], capture_output=True, text=True, env=dict(os.environ))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "computed by the sweep (2 of its 2 halves computed now, via ray)" in r.stderr, r.stderr[-2000:]
    from ddt.sweep.reproduce import TIMINGS, without_timings

    ours, theirs = (d.joinpath("report.md").read_text() for d in (remote, local))
    assert TIMINGS in ours and len(without_timings(ours)) > 10_000
    assert without_timings(ours) == without_timings(theirs)
    # The comparison would see a number that differs: the tables are there.
    assert without_timings(ours.replace("53.33", "53.34", 1)) != without_timings(theirs)


def test_a_node_killed_mid_sweep_leaves_every_cell_once_and_as_a_serial_runs(tmp_path, cluster, cartpole, ddt_train):
    tools = {"ddt_train": ddt_train}
    serial = sweep.load(_grid(tmp_path, "serial", cartpole))
    sweep.run(serial, via="local", jobs=1, tools=tools, progress="none")

    grid = sweep.load(_grid(tmp_path, "ray", cartpole))
    second = next(n for n in cluster.alive() if not n["head"])
    killed = {}

    def kill_when_busy():
        # Once the second node has started a cell that has no result yet: SIGKILL its raylet.
        deadline = time.time() + 300
        while time.time() < deadline and not killed:
            for log in (grid.results / "logs").glob("*.log"):
                key = log.stem
                if second["id"] in log.read_text(errors="replace") and \
                        not (grid.results / "cells" / f"{key}.json").exists():
                    cluster.kill_node(second)
                    killed["key"], killed["at"] = key, time.time()
                    return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_when_busy, daemon=True)
    killer.start()
    t0 = time.time()
    cells, computed = sweep.run(grid, via="ray", address=cluster.address, tools=tools, progress="lines")
    killer.join(timeout=5)
    assert killed, "the second node never ran a cell"
    assert computed == 8
    # The killed cell was attempted on the second node, then again elsewhere (the retry finds
    # the result when the killed node's worker still finished the cell: it lingers a moment).
    attempts = (grid.results / "logs" / f"{killed['key']}.log").read_text().count("# attempt on")
    assert attempts >= 2, attempts
    assert len(cluster.wait_for(1, timeout=90)) == 1  # the GCS marks the node dead after its heartbeats stop
    # Exactly once each, nothing left half-written, and the serial run's bytes.
    names = sorted(p.name for p in (grid.results / "cells").iterdir())
    assert names == sorted(f"{c.key}.json" for c in cells), names
    for c in cells:
        ours = (grid.results / "cells" / f"{c.key}.json").read_bytes()
        theirs = (serial.results / "cells" / f"{c.key}.json").read_bytes()
        assert ours == theirs, c.label()
    print(f"8 cells via Ray in {time.time() - t0:.1f} s, node {second['id'][:8]} killed during cell {killed['key']}")


def _grid(tmp, name, data):
    p = tmp / f"{name}.toml"
    p.write_text(GRID.format(results=f"results-{name}", data=data))
    return p
