"""shared/python/examples/trex_bricks.py (what Breakout rewards follow: bricks gone or a hit): its
measures on hand-made frame stacks and a whole run on a tiny dataset file."""
import importlib.util
import json
import struct
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO

SCRIPT = REPO / "shared" / "python" / "examples" / "trex_bricks.py"
TREE = REPO / "www" / "trees" / "atari-breakout.json"


def load_script():
    spec = importlib.util.spec_from_file_location("trex_bricks", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def stacks(missing_rows, hits):
    """Frame stacks [N, 4, 84, 84]: the brick band (rows 23-36, columns 5-78) lit at 200 except
    `missing_rows[i]` of its 14 rows in the newest frame; where `hits[i]`, the oldest frame has
    every band row lit, so the stack lost those rows' 74 pixels each within its 4 frames."""
    obs = np.zeros((len(missing_rows), 4, 84, 84), np.uint8)
    for i, (gone, hit) in enumerate(zip(missing_rows, hits)):
        for c in range(4):
            obs[i, c, 23:37, 5:79] = 200
        obs[i, 1:, 23:23 + gone, 5:79] = 0
        if not hit:
            obs[i, 0, 23:23 + gone, 5:79] = 0
    return obs


def test_brick_measures_by_hand():
    tb = load_script()
    obs = stacks([0, 7, 14], [False, True, False])
    missing, hit = tb.brick_measures(obs)
    # 0, 7 and 14 of the band's 14 rows dark in the newest frame.
    assert missing.tolist() == [0.0, 0.5, 1.0]
    # Only the second stack lost lit pixels (7 rows x 74 columns) from its oldest frame.
    assert hit.tolist() == [False, True, False]
    # Pixels below the dark threshold (20) count as dark; 20 itself is lit.
    obs[0, 3, 23, 5:79] = 19
    obs[0, 3, 24, 5:79] = 20
    m, _ = tb.brick_measures(obs[:1])
    assert m[0] == pytest.approx(1 / 14)


def test_ranks_and_spearman_by_hand():
    tb = load_script()
    # Ties take their mean rank: 1, 1 share ranks 0 and 1.
    assert tb.ranks(np.array([1.0, 1.0, 2.0])).tolist() == [0.5, 0.5, 2.0]
    assert tb.ranks(np.array([3.0, 1.0, 2.0])).tolist() == [2.0, 0.0, 1.0]
    x = np.array([1.0, 2.0, 3.0, 4.0])
    assert tb.spearman(x, x ** 3) == pytest.approx(1.0)
    assert tb.spearman(x, -x) == pytest.approx(-1.0)
    # d = (0, 0, 1, -1): rho = 1 - 6 * 2 / (4 * 15) = 0.8.
    assert tb.spearman(x, np.array([1.0, 2.0, 4.0, 3.0])) == pytest.approx(0.8)


def test_hit_effect_compares_within_tenths_of_damage():
    tb = load_script()
    # Two tenths with both kinds: hits are +1 and +3 above their neighbours; the middle tenth
    # has no hit and does not count.
    missing = np.array([0.0, 0.0, 0.5, 1.0, 1.0])
    hit = np.array([True, False, False, True, False])
    reward = np.array([2.0, 1.0, 9.0, 7.0, 4.0])
    effect, tenths = tb.hit_effect(reward, missing, hit)
    assert (effect, tenths) == (pytest.approx(2.0), 2)
    assert np.isnan(tb.hit_effect(reward, missing, np.zeros(5, bool))[0])


def write_observations(path, obs):
    header = {"observations": {"dtype": "U8", "shape": list(obs.shape), "data_offsets": [0, obs.nbytes]}}
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 8)
    path.write_bytes(struct.pack("<Q", len(text)) + text + obs.tobytes())


def test_a_run_on_a_tiny_file_writes_the_numbers(tmp_path):
    # Pairs of stacks at equal damage, one hit and one not, at 4, 10 and 14 rows gone.
    obs = stacks([0, 0, 4, 4, 10, 10, 14, 14], [False, False, True, False, True, False, True, False])
    # Vary the rest of the frame so the tree's reward is not the same everywhere.
    for i in range(len(obs)):
        obs[i, :, 50:84, :] = (37 * i) % 256
    data = tmp_path / "tiny.safetensors"
    write_observations(data, obs)
    out = tmp_path / "out.json"
    run = subprocess.run([sys.executable, str(SCRIPT), str(data), str(TREE), "--json", str(out)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "8 stacks, missing bricks 0.000-1.000, 3 hits" in run.stdout
    numbers = json.loads(out.read_text())
    assert (numbers["stacks"], numbers["hits"]) == (8, 3)
    m = numbers["models"][str(TREE)]
    # The same numbers as the script's functions on the tree's rewards, computed here.
    import ddt
    tb = load_script()
    reward = ddt.load(TREE).reward(obs).astype(np.float64)
    missing, hit = tb.brick_measures(obs)
    assert m["spearman_missing_bricks"] == pytest.approx(tb.spearman(reward, missing))
    effect, tenths = tb.hit_effect(reward, missing, hit)
    assert tenths == 3 and np.isfinite(effect)
    assert (m["hit_effect"], m["tenths"]) == (pytest.approx(effect), 3)
    assert m["hit_effect_in_std"] == pytest.approx(effect / reward.std())
    assert not (tmp_path / "out.json.tmp").exists()


def test_a_constant_reward_or_a_wrong_file_is_refused_by_name(tmp_path):
    bad = tmp_path / "bad.safetensors"
    header = json.dumps({"observations": {"dtype": "F32", "shape": [1, 4], "data_offsets": [0, 16]}}).encode()
    bad.write_bytes(struct.pack("<Q", len(header)) + header + bytes(16))
    run = subprocess.run([sys.executable, str(SCRIPT), str(bad), str(TREE)], capture_output=True, text=True)
    assert run.returncode != 0
    assert "bad.safetensors: expected U8 observations" in run.stderr
    # Every stack the same: the reward is constant, nothing to correlate.
    same = tmp_path / "same.safetensors"
    write_observations(same, np.zeros((3, 4, 84, 84), np.uint8))
    run = subprocess.run([sys.executable, str(SCRIPT), str(same), str(TREE)], capture_output=True, text=True)
    assert run.returncode != 0 and "is the same" in run.stderr, run.stderr
