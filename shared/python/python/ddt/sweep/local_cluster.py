"""A Ray cluster of several nodes on this machine, every process on the loopback address, for
the sweep's tests and its benchmark (``ray start --head`` and ``ray start --address`` with
``--node-ip-address 127.0.0.1``, a temporary directory of its own, stopped at the end)::

    with LocalCluster(nodes=2, cpus=1) as c:
        ddt.sweep.run(grid, via="ray", address=c.address)
"""
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path


# One token for every cluster this process starts: Ray's driver reads its token once per process.
_TOKEN = secrets.token_hex(32)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LocalCluster:
    # What a driver of this process needs too (set while the cluster runs).
    DRIVER_ENV = ("RAY_AUTH_TOKEN_PATH",)
    # Ray replaces 127.0.0.1 (and localhost) given as a node's address by the machine's own
    # address; another address of the loopback network it keeps.
    IP = "127.0.0.2"

    def __init__(self, nodes=2, cpus=1, tmp=None):
        self.nodes, self.cpus = nodes, cpus
        # Ray's socket paths must stay short (108 bytes): a short directory under /tmp.
        self.tmp = Path(tmp or tempfile.mkdtemp(prefix="ddt-ray-", dir="/tmp"))
        self.port = free_port()
        self.address = f"{self.IP}:{self.port}"
        self.ray = str(Path(sys.executable).with_name("ray"))
        self.env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
        # Ray's token authentication, with a token of this cluster's own (the driver gets the
        # same RAY_AUTH_TOKEN_PATH while the cluster runs).
        self.token_file = self.tmp / "auth_token"
        self.env.update(RAY_USAGE_STATS_ENABLED="0", RAY_BACKEND_LOG_LEVEL="error",
                        RAY_AUTH_TOKEN_PATH=str(self.token_file))
        self._saved_env = None

    def _ray(self, *args):
        r = subprocess.run([self.ray, *args], env=self.env, capture_output=True, text=True, timeout=180)
        if r.returncode != 0:
            raise RuntimeError(f"`ray {' '.join(args)}` failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
        return r.stdout

    def start(self):
        self.token_file.write_text(_TOKEN)
        self.token_file.chmod(0o600)
        self._saved_env = {k: os.environ.get(k) for k in self.DRIVER_ENV}
        for k in self.DRIVER_ENV:
            os.environ[k] = self.env[k]
        common = ["--num-cpus", str(self.cpus), "--node-ip-address", self.IP, "--disable-usage-stats"]
        self._ray("start", "--head", "--port", str(self.port), "--temp-dir", str(self.tmp),
                  "--include-dashboard", "false", "--dashboard-host", self.IP,
                  "--ray-client-server-port", str(free_port()), *common)
        for _ in range(self.nodes - 1):
            self._ray("start", "--address", self.address, *common)
        self.wait_for(self.nodes)
        return self

    def alive(self):
        """The nodes alive now, as ``ray.nodes()`` says (through a short-lived driver)."""
        code = ("import json, ray; ray.init(address=%r, logging_level='ERROR', log_to_driver=False); "
                "print('NODES ' + json.dumps([{'id': n['NodeID'], 'ip': n['NodeManagerAddress'], 'port': n['NodeManagerPort'], "
                "'head': n.get('Labels', {}).get('ray.io/node-type') == 'head' or n['Resources'].get('node:__internal_head__', 0) > 0, "
                "'cpus': n['Resources'].get('CPU', 0), 'socket': n['RayletSocketName']} for n in ray.nodes() if n['Alive']]), flush=True)" % self.address)
        r = subprocess.run([sys.executable, "-c", code], env=self.env, capture_output=True, text=True, timeout=120)
        if r.returncode != 0:
            raise RuntimeError(f"ray.nodes() failed: {r.stderr}")
        import json

        # Ray may print its own lines (a dead node's notices) around ours.
        line = next((x for x in r.stdout.splitlines() if x.startswith("NODES ")), None)
        if line is None:
            raise RuntimeError(f"ray.nodes() printed no nodes: {r.stdout[-2000:]}")
        return json.loads(line[len("NODES "):])

    def wait_for(self, n, timeout=60):
        t0 = time.time()
        while time.time() - t0 < timeout:
            nodes = self.alive()
            if len(nodes) == n:
                return nodes
            time.sleep(0.5)
        raise RuntimeError(f"the cluster at {self.address} has {len(self.alive())} nodes alive, expected {n}")

    def raylet_pid(self, node):
        """The pid of the raylet of ``node`` (one of :meth:`alive`'s), found by its socket."""
        import psutil

        for p in psutil.process_iter(["name", "cmdline"]):
            cmd = p.info["cmdline"] or []
            if p.info["name"] == "raylet" and f"--raylet_socket_name={node['socket']}" in cmd:
                return p.pid
        raise RuntimeError(f"no raylet with the socket {node['socket']}")

    def kill_node(self, node):
        """SIGKILL to ``node``'s raylet (its workers go with it)."""
        os.kill(self.raylet_pid(node), signal.SIGKILL)

    def listening(self):
        """Every TCP address a Ray process of this machine listens on."""
        import psutil

        ray_pids = set()
        for p in psutil.process_iter(["name", "cmdline"]):
            text = " ".join(p.info["cmdline"] or []) + " " + (p.info["name"] or "")
            if str(self.tmp) in text or "raylet" in text or "gcs_server" in text or "ray::" in text:
                ray_pids.add(p.pid)
        return sorted({(c.laddr.ip, c.laddr.port) for c in psutil.net_connections("tcp")
                       if c.status == psutil.CONN_LISTEN and c.pid in ray_pids})

    def stop(self):
        subprocess.run([self.ray, "stop", "--force"], env=self.env, capture_output=True, timeout=120)
        shutil.rmtree(self.tmp, ignore_errors=True)
        for k, v in (self._saved_env or {}).items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v

    def __enter__(self):
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc):
        self.stop()
