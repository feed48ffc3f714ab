"""shared/python/examples/beamrider_events.py: BeamRider stacks at kills, deaths and plain play,
written as states `ddt-train inspect --state` reads. Needs the optional ale-py (setup-atari.sh)."""
import json
import subprocess
import sys

import pytest

pytest.importorskip("ale_py", reason="ale_py is not installed (optional: bash scripts/setup-atari.sh)")

from conftest import REPO, ddt_train_path

SCRIPT = REPO / "shared" / "python" / "examples" / "beamrider_events.py"
TREE = REPO / "www" / "trees" / "atari-beamrider-nopenalty.json"


def test_the_stacks_are_states_a_tree_reads(tmp_path):
    out = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    counts = dict(line.split() for line in out.stdout.split("\n") if line.strip())
    assert set(counts) == {"kill", "death", "plain"}, out.stdout
    assert all(int(n) > 0 for n in counts.values()), f"random play shows every kind: {counts}"
    for kind in counts:
        state = json.loads((tmp_path / f"{kind}-0.json").read_text())
        assert len(state) == 4 * 84 * 84 and 0.0 <= min(state) and max(state) <= 1.0
    inspected = subprocess.run([str(ddt_train_path()), "inspect", str(TREE), "--state",
                                str(tmp_path / "kill-0.json")], capture_output=True, text=True)
    assert inspected.returncode == 0, inspected.stderr
    assert "soft" in inspected.stdout
