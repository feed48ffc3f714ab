"""shared/python/examples/sb3_cartpole.py (SB3's PPO beside ddt-train's on CartPole from the
edge): its statistics by hand, and both implementations end to end at toy length, with resume
and the report. Stable-Baselines3 comes from scripts/setup-sb3.sh, which the test command runs."""
import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, ddt_train_path

SCRIPT = REPO / "shared" / "python" / "examples" / "sb3_cartpole.py"


def load_script():
    spec = importlib.util.spec_from_file_location("sb3_cartpole", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_stats_give_mean_std_and_the_interquartile_mean():
    s = load_script()
    m, sd, iqm = s.stats([10, 0, 0, 1, 2, 3, 10, 10])
    assert m == pytest.approx(4.5)
    assert sd == pytest.approx(np.std([10, 0, 0, 1, 2, 3, 10, 10]))
    # Sorted 0 0 | 1 2 3 10 | 10 10: the middle half's mean.
    assert iqm == pytest.approx(4.0)


def run(*args):
    out = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out


def test_both_implementations_write_cells_resume_and_report(tmp_path):
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 is installed by scripts/setup-sb3.sh")
    exe = ddt_train_path()
    assert exe.is_file(), f"{exe} not found: build it with `cargo build -p ddt-train` or set DDT_TRAIN"
    common = ["--out", str(tmp_path), "--seeds", "1", "--steps", "64", "--episodes", "2"]
    run("run", "--impl", "sb3", *common)
    run("run", "--impl", "rust", "--ddt-train", str(exe), *common)
    cells = sorted(p.name for p in (tmp_path / "cells").glob("*.json"))
    assert cells == sorted(f"{impl}__{r}.json" for impl in ("rust", "sb3")
                           for r in ("cartpole", "cartpole-data1", "true"))
    for name in cells:
        c = json.loads((tmp_path / "cells" / name).read_text())
        assert c["steps"] == 64 and len(c["runs"]) == 1 and len(c["runs"][0]["returns"]) == 2
        # True returns of the fixed-horizon CartPole: whole steps on the track, at most 200.
        assert all(0 <= r <= 200 and r == int(r) for r in c["runs"][0]["returns"]), c
    # A second run finds every cell and skips it.
    again = run("run", "--impl", "sb3", *common)
    assert again.stderr.count("done, skipped") == 3
    table = run("report", "--out", str(tmp_path)).stdout
    s = load_script()
    for name in cells:
        c = json.loads((tmp_path / "cells" / name).read_text())
        m, sd, iqm = s.stats(c["runs"][0]["returns"])
        label = "Stable-Baselines3 PPO" if c["impl"] == "sb3" else "ddt-train PPO (Rust)"
        assert f"| {c['reward']} | {label} | 1 | {m:.1f} ({sd:.1f}), {iqm:.1f} |" in table, table
