"""Shared helpers: the repository's paths and ``ddt-train inspect`` as the reference."""
import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
TREES = sorted((REPO / "www" / "trees").glob("*.json"))
BASELINES = sorted((REPO / "docs" / "reproduction" / "paper" / "runs").glob("*/model.json"))


def ddt_train_path():
    """The ddt-train binary: $DDT_TRAIN (the test command sets it), else the debug build of the
    shared target dir."""
    if os.environ.get("DDT_TRAIN"):
        return Path(os.environ["DDT_TRAIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "debug" / "ddt-train"


@pytest.fixture(scope="session")
def ddt_train():
    """The ddt-train binary's path, as a string for subprocess."""
    exe = ddt_train_path()
    if not exe.is_file():
        pytest.fail(f"{exe} not found: build it with `cargo build -p ddt-train` or set DDT_TRAIN")
    return str(exe)


@pytest.fixture(scope="session")
def inspect(tmp_path_factory):
    """``inspect(model_path, states)``: ddt-train's per-state outputs (a list of dicts) for a list
    of raw states (lists of floats)."""
    exe = ddt_train_path()
    if not exe.is_file():
        pytest.fail(f"{exe} not found: build it with `cargo build -p ddt-train` or set DDT_TRAIN")
    tmp = tmp_path_factory.mktemp("states")

    def run(model, states):
        f = tmp / "states.json"
        f.write_text(json.dumps([[float(v) for v in s] for s in states]))
        out = subprocess.run([str(exe), "inspect", str(model), "--state", str(f)],
                             check=True, capture_output=True, text=True)
        return json.loads(out.stdout)

    return run
