"""ddt.write_dataset / ddt.read_dataset: numpy arrays to a dataset file and back through
ddt-learn, the file ddt-train reads (its `data validate` is the outside check)."""
import os
import subprocess

import numpy as np
import pytest

import ddt


def small(n_pairs=4):
    obs = np.random.default_rng(0).normal(size=(100, 2)).astype(np.float32)
    return {
        "observations": obs,
        "steps": np.arange(100),                                   # int: stored as int64
        "snippets": np.array([[10 * i, 10] for i in range(10)]),
        "pairs": np.array([[0, 1], [2, 3], [4, 5], [6, 7]][:n_pairs]),
        "labels": np.array([1.0, 0.0, 0.5, 1.0][:n_pairs], np.float32),
        "split": np.array([0, 0, 0, 1][:n_pairs], np.uint8),
    }, {"environment": "mine", "source": "a test", "labeler": "people",
        "feature_names": ["speed", "angle"]}


def test_arrays_round_trip_and_ddt_train_reads_the_file(tmp_path, ddt_train):
    tensors, meta = small()
    path = tmp_path / "mine.safetensors"
    ddt.write_dataset(path, tensors, meta)
    back = ddt.read_dataset(path)
    assert back.pairs == 4
    assert back.meta["environment"] == "mine" and back.meta["format"] == "ddt-preferences"
    np.testing.assert_array_equal(back.tensors["observations"], tensors["observations"])
    np.testing.assert_array_equal(back.tensors["pairs"], tensors["pairs"])
    assert back.tensors["steps"].dtype == np.int64
    np.testing.assert_array_equal(back.tensors["labels"], tensors["labels"])
    out = subprocess.run([ddt_train, "data", "validate", str(path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "3 train" in out.stdout and "1 validation" in out.stdout, out.stdout


def test_bad_input_names_the_tensor_and_leaves_the_old_file(tmp_path):
    tensors, meta = small()
    path = tmp_path / "mine.safetensors"
    ddt.write_dataset(path, tensors, meta)
    before = path.read_bytes()
    bad = dict(tensors, pairs=np.array([[0, 1], [2, 3], [4, 5], [6, 99]]))
    with pytest.raises(ValueError, match="pairs"):
        ddt.write_dataset(path, bad, meta)
    with pytest.raises(ValueError, match="labels"):
        ddt.write_dataset(path, dict(tensors, labels=np.array([1.0, 0.0, 2.0, 1.0], np.float32)), meta)
    with pytest.raises(ValueError, match="complex64"):
        ddt.write_dataset(path, dict(tensors, labels=tensors["labels"].astype(np.complex64)), meta)
    with pytest.raises(ValueError, match="labeler"):
        ddt.write_dataset(path, tensors, {"environment": "mine", "source": "a test"})
    assert path.read_bytes() == before, "a refused write leaves the file as it was"
    assert not [p for p in os.listdir(tmp_path) if p != "mine.safetensors"], "no temp files left"
    with pytest.raises(FileNotFoundError):
        ddt.read_dataset(tmp_path / "absent.safetensors")


def test_the_file_is_the_bytes_ddt_train_writes(tmp_path, ddt_train):
    """Written by ddt-learn's writer: `data compact` rewrites a file through the same writer, and
    on a dataset whose pairs show every observation it changes no byte."""
    tensors, meta = small()
    tensors = dict(tensors, pairs=np.array([[0, 1], [2, 3], [4, 5], [6, 7], [8, 9]]),
                   labels=np.array([1.0, 0.0, 0.5, 1.0, 0.0], np.float32),
                   split=np.array([0, 0, 0, 1, 1], np.uint8))
    path = tmp_path / "mine.safetensors"
    ddt.write_dataset(path, tensors, meta)
    again = tmp_path / "again.safetensors"
    out = subprocess.run([ddt_train, "data", "compact", str(path), "--out", str(again)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert again.read_bytes() == path.read_bytes()


def test_a_tensor_the_format_lacks_is_refused_not_dropped(tmp_path):
    tensors, meta = small()
    with pytest.raises(ValueError, match="rewards_i_made_up"):
        ddt.write_dataset(tmp_path / "x.safetensors",
                          dict(tensors, rewards_i_made_up=np.zeros(4, np.float32)), meta)
    assert not (tmp_path / "x.safetensors").exists()
