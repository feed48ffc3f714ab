"""ddt.RewardModel (the baselines' model.json) against ddt-train, and its errors."""
import json

import numpy as np
import pytest

import ddt
from conftest import BASELINES, REPO
from test_tree import mnist_digits


@pytest.mark.parametrize("path", BASELINES, ids=lambda p: p.parent.name)
def test_every_committed_baseline_equals_ddt_train_inspect(path, inspect):
    model = ddt.RewardModel.load(path)
    if model.kind == "cnn":
        obs = mnist_digits()[:10]
        raw = obs.reshape(len(obs), -1).astype(np.float64) / 255.0
    else:
        assert model.input_spec["names"] == ["cart_position", "pole_angle"]
        obs = np.random.default_rng(2).uniform([-3, -0.3], [3, 0.3], size=(50, 2)).astype(np.float32)
        raw = obs.astype(np.float64)
    want = [w["reward"] for w in inspect(path, raw.tolist())]
    np.testing.assert_allclose(model.reward(obs), want, rtol=1e-5, atol=1e-5)
    assert model.reward(obs[0]) == pytest.approx(want[0], abs=1e-5)


def test_an_mlp_worked_by_hand():
    # 1 -> [2] -> 1: hidden h = LeakyReLU(x * [1, -1] + [0, 0]); reward = h . [2, 3] + 0.5.
    text = json.dumps({"format": "ddt-train-model", "version": 1,
                       "model": {"kind": "burn", "config": {"model": "mlp", "input": 1, "hidden": [2]},
                                 "params": [[1.0, -1.0], [0.0, 0.0], [2.0, 3.0], [0.5]]}})
    model = ddt.RewardModel.from_json(text)
    x = np.array([[1.0], [-2.0]], np.float32)
    # x = 1: h = (1, -0.01) -> 2 - 0.03 + 0.5; x = -2: h = (-0.02, 2) -> -0.04 + 6 + 0.5.
    np.testing.assert_allclose(model.reward(x), [2.47, 6.46], rtol=1e-6)
    assert model.input_spec == {"kind": "features", "names": ["feature_0"]}


def test_model_errors():
    path = BASELINES[0]
    model = ddt.RewardModel.load(path)
    with pytest.raises(ValueError, match="mode: expected 'soft' for a mlp model"):
        model.reward(np.zeros(2, np.float32), mode="argmax")
    with pytest.raises(ValueError, match=r"expected shape \(N, 2\) or \(2,\)"):
        model.reward(np.zeros((1, 3), np.float32))
    text = json.loads(path.read_text())
    text["model"]["params"][0] = text["model"]["params"][0][:-1]
    with pytest.raises(ValueError, match="MLP parameter 0: expected 32 values, found 31"):
        ddt.RewardModel.from_json(json.dumps(text))
    with pytest.raises(ValueError, match="ddt-train-model"):
        ddt.RewardModel.from_json((REPO / "www" / "trees" / "cartpole.json").read_text())


def test_a_trex_cnn_equals_ddt_train_inspect(inspect, tmp_path):
    # T-REX's Atari network (4x84x84 -> convs 16 k7 s3, k5 s2, k3, k3 -> FC 784-64-1) with
    # random weights: no recorded Atari model is committed, so this one is made here.
    rng = np.random.default_rng(5)
    convs = [(7, 3, 4), (5, 2, 16), (3, 1, 16), (3, 1, 16)]
    params = []
    for k, _, c in convs:
        params += [rng.normal(0, 0.1, 16 * c * k * k).tolist(), rng.normal(0, 0.1, 16).tolist()]
    params += [rng.normal(0, 0.05, 784 * 64).tolist(), rng.normal(0, 0.1, 64).tolist(),
               rng.normal(0, 0.1, 64).tolist(), [0.1]]
    config = {"model": "cnn", "channels": 4, "height": 84, "width": 84, "hidden": [64],
              "leaky_relu_slope": 0.01,
              "convs": [{"out_channels": 16, "kernel": k, "stride": s} for k, s, _ in convs]}
    path = tmp_path / "model.json"
    path.write_text(json.dumps({"format": "ddt-train-model", "version": 1,
                                "model": {"kind": "burn", "config": config, "params": params}}))
    model = ddt.load(path)
    assert model.kind == "cnn" and model.input_shape == [4, 84, 84]
    stacks = rng.integers(0, 256, size=(3, 4, 84, 84), dtype=np.uint8)
    want = [w["reward"] for w in inspect(path, (stacks.reshape(3, -1) / 255.0).tolist())]
    np.testing.assert_allclose(model.reward(stacks), want, rtol=1e-5, atol=1e-5)
