"""ddt.RewardTree against ddt-train on every bundled tree, and its errors."""
import base64
import json

import numpy as np
import pytest

import ddt
from conftest import REPO, TREES

TOL = dict(rtol=1e-5, atol=1e-5)


def mnist_digits():
    samples = json.loads((REPO / "www" / "samples" / "mnist-digits.json").read_text())["samples"]
    raw = [base64.urlsafe_b64decode(s["pixels"] + "=" * (-len(s["pixels"]) % 4)) for s in samples]
    return np.stack([np.frombuffer(r, np.uint8) for r in raw]).reshape(-1, 1, 28, 28)


def states_for(tree, rng):
    """Raw states for a tree: features spread over (and beyond) the display ranges; images as
    uint8 (MNIST trees get real digits, Atari trees random levels and a blank screen)."""
    spec = tree.input_spec
    if spec["kind"] == "features":
        ranges = np.array(spec.get("display_ranges") or [[-1, 1]] * len(spec["names"]), np.float32)
        lo, hi = ranges[:, 0], ranges[:, 1]
        x = lo + (hi - lo) * rng.uniform(-0.25, 1.25, size=(64, len(lo))).astype(np.float32)
        return np.concatenate([x, [lo, hi, (lo + hi) / 2]]).astype(np.float32)
    shape = tree.input_shape
    if shape == [1, 28, 28]:
        return mnist_digits()[:12]
    x = rng.integers(0, 256, size=(3, *shape), dtype=np.uint8)
    return np.concatenate([x, np.zeros((1, *shape), np.uint8)])


@pytest.mark.parametrize("path", TREES, ids=lambda p: p.stem)
def test_every_bundled_tree_equals_ddt_train_inspect(path, inspect):
    tree = ddt.RewardTree.load(path)
    obs = states_for(tree, np.random.default_rng(0))
    if obs.dtype == np.uint8:
        lo, hi = tree.input_spec["value_range"]
        raw = lo + obs.astype(np.float64) / 255.0 * (hi - lo)
    else:
        raw = obs.astype(np.float64)
    want = inspect(path, raw.reshape(len(raw), -1).tolist())
    np.testing.assert_allclose(tree.reward(obs), [w["soft_reward"] for w in want], **TOL)
    np.testing.assert_allclose(tree.reward(obs, mode="argmax"), [w["argmax_reward"] for w in want], **TOL)
    np.testing.assert_array_equal(tree.leaf(obs), [w["argmax_leaf"] for w in want])
    np.testing.assert_allclose(tree.routing(obs), [w["routing"] for w in want], **TOL)
    np.testing.assert_allclose(tree.path_probabilities(obs), [w["path"] for w in want], **TOL)
    # One state without the batch axis: Python scalars and 1-D arrays, the same numbers.
    assert isinstance(tree.reward(obs[0]), float)
    assert tree.reward(obs[0]) == pytest.approx(want[0]["soft_reward"], abs=1e-5)
    assert isinstance(tree.leaf(obs[0]), int)
    np.testing.assert_allclose(tree.routing(obs[0]), want[0]["routing"], **TOL)


def test_float64_and_non_contiguous_inputs_give_the_float32_results():
    tree = ddt.RewardTree.load(REPO / "www" / "trees" / "cartpole.json")
    x = np.random.default_rng(1).uniform(-2.5, 2.5, size=(40, 2)).astype(np.float32)
    want = tree.reward(x)
    np.testing.assert_array_equal(tree.reward(x.astype(np.float64)), want)
    wide = np.zeros((40, 4), np.float32)
    wide[:, [0, 2]] = x
    np.testing.assert_array_equal(tree.reward(wide[:, ::2]), want)  # a strided view
    np.testing.assert_array_equal(tree.reward(np.asfortranarray(x)), want)
    assert tree.reward(x[:0]).shape == (0,)


def test_uint8_images_are_scaled_as_the_input_spec_says():
    tree = ddt.RewardTree.load(REPO / "www" / "trees" / "mnist-0-3.json")
    digits = mnist_digits()[:5]
    np.testing.assert_allclose(tree.reward(digits), tree.reward(digits.astype(np.float32) / 255), **TOL)


def test_soft_reward_is_the_path_weighted_leaf_reward():
    # An independent reading of the format: sum over leaves of P_l(x) * E[R | leaf l].
    tree = ddt.RewardTree.load(REPO / "www" / "trees" / "cartpole.json")
    x = np.array([[0.0, 0.0], [2.4, 0.1], [-2.4, -0.1]], np.float32)
    p = tree.path_probabilities(x)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-6)
    np.testing.assert_allclose(tree.reward(x), p @ np.array(tree.leaf_rewards), rtol=1e-5)


def test_a_depth_one_tree_worked_by_hand():
    # p(left) = sigmoid(2x); leaves worth 0 (left) and 1 (right, the interpolation's top).
    tree = ddt.RewardTree.from_json(json.dumps({
        "format": "ddt-reward-tree", "version": 1,
        "input": {"kind": "features", "names": ["x"]}, "depth": 1, "beta": 1.0,
        "nodes": [{"kind": "simple", "weights": [2.0], "bias": 0.0}],
        "leaves": {"kind": "interpolation", "r_min": 0.0, "r_max": 1.0,
                   "logits": [[30.0, 0.0], [0.0, 30.0]]}}))
    x = np.array([[0.0], [1.0]], np.float32)
    left = 1 / (1 + np.exp(-2.0))  # p(left) at x = 1
    np.testing.assert_allclose(tree.routing(x)[:, 0], [0.5, left], rtol=1e-6)
    np.testing.assert_allclose(tree.reward(x), [0.5, 1 - left], atol=1e-6)
    assert list(tree.leaf(x)) == [0, 0]
    # x = -3 routes right (p(left) = sigmoid(-6)): the right leaf's reward, 1; x = 3 the left's, 0.
    assert tree.reward(np.array([-3.0], np.float32), mode="argmax") == pytest.approx(1.0, abs=1e-6)
    assert tree.reward(np.array([3.0], np.float32), mode="argmax") == pytest.approx(0.0, abs=1e-6)
    assert tree.metadata == {} and tree.input_spec["names"] == ["x"]


def test_bad_files_raise_with_ddt_cores_message(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.json"):
        ddt.RewardTree.load(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "ddt-reward-tree", "version": 1, "depth": 1}')
    with pytest.raises(ValueError, match="bad.json"):
        ddt.RewardTree.load(bad)
    text = json.loads((REPO / "www" / "trees" / "cartpole.json").read_text())
    text["nodes"][1]["weights"] = [1.0]
    with pytest.raises(ValueError, match=r"nodes\[1\]\.weights.*expected.*found"):
        ddt.RewardTree.from_json(json.dumps(text))
    with pytest.raises(ValueError, match="at `.`: EOF while parsing"):
        ddt.RewardTree.from_json("{")


def test_wrong_shapes_dtypes_modes_and_nan_raise_value_error():
    tree = ddt.RewardTree.load(REPO / "www" / "trees" / "cartpole.json")
    with pytest.raises(ValueError, match=r"expected shape \(N, 2\) or \(2,\).*found \(3, 4\)"):
        tree.reward(np.zeros((3, 4), np.float32))
    with pytest.raises(ValueError, match=r"found \(2, 2, 2\)"):
        tree.reward(np.zeros((2, 2, 2), np.float32))
    with pytest.raises(ValueError, match="expected dtype float32 or float64.*found int64"):
        tree.reward(np.zeros((3, 2), np.int64))
    with pytest.raises(ValueError, match="uint8 is for image models"):
        tree.reward(np.zeros((3, 2), np.uint8))
    with pytest.raises(ValueError, match="mode: expected 'soft' or 'argmax'"):
        tree.reward(np.zeros(2, np.float32), mode="hard")
    x = np.zeros((4, 2), np.float32)
    x[2, 1] = np.nan
    with pytest.raises(ValueError, match="state 2 gives a NaN reward.*found NaN at value 1"):
        tree.reward(x)
    with pytest.raises(ValueError, match="the state gives a NaN reward"):
        tree.reward(x[2])
    image = ddt.RewardTree.load(REPO / "www" / "trees" / "mnist-0-1.json")
    with pytest.raises(ValueError, match=r"\(N, 1, 28, 28\) or \(1, 28, 28\).*found \(5, 784\)"):
        image.reward(np.zeros((5, 784), np.float32))
    with pytest.raises(ValueError, match="float32, float64 or uint8.*found float16"):
        image.reward(np.zeros((1, 28, 28), np.float16))


def test_infinite_features_saturate_the_nodes():
    tree = ddt.RewardTree.load(REPO / "www" / "trees" / "cartpole.json")
    far = tree.reward(np.array([[1e30, 0.0]], np.float32))
    inf = tree.reward(np.array([[np.inf, 0.0]], np.float32))
    np.testing.assert_allclose(inf, far, atol=1e-6)


def test_ddt_load_opens_trees_models_and_run_directories(tmp_path):
    assert isinstance(ddt.load(REPO / "www" / "trees" / "cartpole.json"), ddt.RewardTree)
    run = REPO / "docs" / "reproduction" / "paper" / "runs" / "train__cartpole-data1__mlp"
    assert isinstance(ddt.load(run), ddt.RewardModel)
    assert isinstance(ddt.load(str(run / "model.json")), ddt.RewardModel)
    with pytest.raises(FileNotFoundError):
        ddt.load(tmp_path)
