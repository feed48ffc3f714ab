"""``ddt.sweep`` without Ray: grid files and their mistakes, cell keys, the statistics against
rliable itself, and a local sweep of ``ddt-train label simulate`` cells (skipped when finished,
a corrupt result computed again, the report)."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ddt import sweep
from ddt.sweep import stats
from ddt.sweep.grid import GridError

REPO = Path(__file__).resolve().parents[3]


def write(tmp, text, name="grid.toml"):
    p = tmp / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def cartpole(tmp_path_factory, ddt_train):
    """A small CartPole dataset (the fast preset's 300 + 100 pairs)."""
    d = tmp_path_factory.mktemp("sweep-data")
    subprocess.run([ddt_train, "data", "create", "cartpole", "--preset", "fast", "--out",
                    str(d / "cartpole.safetensors")], check=True, capture_output=True)
    return d / "cartpole.safetensors"


GRID = """kind = "label_simulate"
results = "results"
[cell]
data = "{data}"
budgets = [10, 20]
preset = "paper"
[axes]
strategy = ["random", "uncertain"]
seed = {{ range = [0, 2] }}
[report]
lines = "strategy"
"""


@pytest.mark.parametrize("text, says", [
    ('kind = "loop"\nresults = "r"\n[axes]\nteacher = ["oracle"]\nquery = ["random"]\nseed = [0]\nfoo = [1]\n',
     "axes.foo: unknown parameter 'foo' for kind 'loop'"),
    ('kind = "loop"\nresults = "r"\n[axes]\nteacher = []\nquery = ["random"]\nseed = [0]\n',
     "axes.teacher: expected at least one value, found an empty axis"),
    ('kind = "loop"\nresults = "r"\n[axes]\nteacher = ["oracle"]\nquery = ["sideways"]\nseed = [0]\n',
     "axes.query: expected one of 'random', 'uncertain', 'disagreement', found 'sideways'"),
    ('kind = "loop"\nresults = "r"\n[axes]\nteacher = ["oracle"]\nseed = [0]\n',
     "expected a value for 'query'"),
    ('kind = "loops"\nresults = "r"\n', "kind: expected one of atari_rl, label_simulate, loop, reproduce, found 'loops'"),
    ('kind = "loop"\nresults = "r"\nextra = 1\n', "unknown key 'extra'"),
    ('kind = "loop"\nresults = "r"\n[cell]\nseed = 1\n[axes]\nseed = [0]\nteacher = ["oracle"]\nquery = ["random"]\n',
     "cell.seed: expected a parameter set once"),
    ('kind = "loop"\nresults = "r"\n[cell]\nbudgets = [1, "x"]\n[axes]\nseed = [0]\nteacher = ["oracle"]\nquery = ["random"]\n',
     "cell.budgets: expected a list of whole numbers"),
    ('kind = "label_simulate"\nresults = "r"\n[cell]\ndata = "missing.safetensors"\n[axes]\nstrategy = ["random"]\nseed = [0]\n',
     "cell parameter 'data': expected a readable file"),
    ('kind = "loop"\nresults = "r"\n[axes]\nteacher = ["oracle"]\nquery = ["random"]\nseed = [0]\n[report]\nlines = "colour"\n',
     "report.lines: expected an axis"),
    ("kind = [", "not TOML"),
])
def test_a_bad_grid_is_refused_naming_the_file_and_key(tmp_path, text, says):
    path = write(tmp_path, text)
    with pytest.raises(GridError) as e:
        sweep.load(path).cells()
    assert str(path) in str(e.value) and says in str(e.value), str(e.value)


def test_keys_follow_the_parameters_and_the_input_files(tmp_path):
    (tmp_path / "d.safetensors").write_bytes(b"one")
    path = write(tmp_path, GRID.format(data="d.safetensors"))
    cells = sweep.load(path).cells()
    assert [c.label() for c in cells] == ["strategy=random seed=0", "strategy=random seed=1",
                                          "strategy=uncertain seed=0", "strategy=uncertain seed=1"]
    assert len({c.key for c in cells}) == 4
    again = sweep.load(path).cells()
    assert [c.key for c in again] == [c.key for c in cells]
    (tmp_path / "d.safetensors").write_bytes(b"two")
    changed = sweep.load(path).cells()
    assert not {c.key for c in changed} & {c.key for c in cells}
    assert changed[0].params == cells[0].params  # the path as written, not resolved


@pytest.mark.filterwarnings("ignore::FutureWarning")  # arch's, about rliable's RandomState
def test_the_statistics_are_rliables():
    from rliable import library as rly
    from rliable import metrics
    from scipy.stats import trim_mean

    rng = np.random.default_rng(3)
    for shape in [(10,), (7,), (10, 3), (5, 4)]:
        x = rng.gamma(2.0, 10.0, size=shape)
        assert stats.iqm(x) == pytest.approx(trim_mean(x, 0.25, axis=None), abs=1e-12)
        m = x if x.ndim == 2 else x[:, None]
        point, ci = rly.get_interval_estimates({"a": m}, lambda s: np.array([metrics.aggregate_iqm(s)]),
                                               reps=20_000, random_state=np.random.RandomState(0))
        ours = stats.stratified_bootstrap_iqm(m, reps=20_000, seed=1)
        assert ours[0] == pytest.approx(point["a"][0], abs=1e-12)
        spread = ci["a"][1, 0] - ci["a"][0, 0]
        # Two independent bootstraps of 20,000 resamples: the ends agree to a few % of the width.
        assert abs(ours[1] - ci["a"][0, 0]) < 0.05 * spread and abs(ours[2] - ci["a"][1, 0]) < 0.05 * spread, \
            (shape, ours, ci["a"][:, 0])
    # By hand: 8 values, 2 cut from each end, the middle four's mean.
    assert stats.iqm([1, 100, 2, 3, 4, 5, -50, 6]) == pytest.approx((2 + 3 + 4 + 5) / 4)


def test_a_local_sweep_skips_finished_cells_and_recomputes_a_corrupt_one(tmp_path, cartpole, ddt_train):
    path = write(tmp_path, GRID.format(data=str(cartpole)))
    grid = sweep.load(path)
    tools = {"ddt_train": ddt_train}
    cells, computed = sweep.run(grid, via="local", jobs=2, tools=tools, progress="none")
    assert computed == 4
    files = {c.key: (grid.results / "cells" / f"{c.key}.json").read_bytes() for c in cells}
    record = json.loads(files[cells[0].key])
    assert record["params"]["strategy"] == "random" and len(record["result"]["points"]) == 2
    assert all(0.0 <= p["accuracy_soft"] <= 1.0 for p in record["result"]["points"])
    # Run again: nothing to compute.
    assert sweep.run(grid, via="local", jobs=2, tools=tools, progress="none")[1] == 0
    # A corrupt result is said, set aside and computed again, to the same bytes.
    victim = grid.results / "cells" / f"{cells[2].key}.json"
    victim.write_text('{"kind": "label_simulate", "resu')
    out = subprocess.run([sys.executable, "-m", "ddt.sweep", str(path), "--ddt-train", ddt_train,
                          "--progress", "lines"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert f"cell {cells[2].key} (strategy=uncertain seed=0): its result file is corrupt" in out.stderr
    assert "1 computed now, 3 finished before" in out.stderr
    assert victim.read_bytes() == files[cells[2].key]
    assert len(list((grid.results / "cells").glob("*.corrupt-*"))) == 1
    # The report: every number from the results.
    summary = json.loads((grid.results / "report" / "summary.json").read_text())
    soft = {c.key: json.loads(files[c.key])["result"]["points"] for c in cells}
    random10 = [p[0]["accuracy_soft"] for c in cells if c.params["strategy"] == "random"
                for p in [soft[c.key]]]
    row = summary["metrics"]["accuracy_soft"]["strategy=random"]["10"]
    assert row["n"] == 2 and row["mean"] == pytest.approx(np.mean(random10)) \
        and row["iqm"] == pytest.approx(stats.iqm(random10))
    assert (grid.results / "report" / "report.png").stat().st_size > 10_000
    assert "| random | 2 |" in (grid.results / "report" / "README.md").read_text()


def test_a_failing_cell_names_its_command_and_log(tmp_path, cartpole, ddt_train):
    path = write(tmp_path, GRID.format(data=str(cartpole)).replace("budgets = [10, 20]", "budgets = [5]"))
    with pytest.raises(sweep.SweepError) as e:
        sweep.run(sweep.load(path), via="local", tools={"ddt_train": ddt_train}, progress="none")
    text = str(e.value)
    assert "4 of 4 cells failed" in text and "label simulate" in text and ".log" in text, text


def test_no_ray_cluster_at_the_address_is_a_clear_error(tmp_path, cartpole, ddt_train):
    path = write(tmp_path, GRID.format(data=str(cartpole)))
    out = subprocess.run([sys.executable, "-m", "ddt.sweep", str(path), "--via", "ray", "--address",
                          "127.0.0.1:1", "--ddt-train", ddt_train], capture_output=True, text=True)
    assert out.returncode == 2
    assert "no Ray cluster at --address 127.0.0.1:1: nothing answers there" in out.stderr, out.stderr


def test_loop_cells_report_each_budget_at_the_round_loop_report_picks(tmp_path, ddt_train):
    path = write(tmp_path, """kind = "loop"
results = "results"
[cell]
preset = "fast"
budgets = [10, 20]
per_round = 10
steps_per_round = 512
eval_episodes = 3
[axes]
teacher = ["oracle", "none"]
query = ["disagreement"]
seed = [0]
""")
    grid = sweep.load(path)
    cells, computed = sweep.run(grid, via="local", jobs=2, tools={"ddt_train": ddt_train}, progress="none")
    assert computed == 2
    for c in cells:
        result = json.loads((grid.results / "cells" / f"{c.key}.json").read_text())["result"]
        rounds = result["rounds"]
        assert all("seconds" not in r for r in rounds) and rounds[0]["round"] == 0
        for b in (10, 20):
            at = result["at"][str(b)]
            if c.params["teacher"] == "none":
                assert at["round"] == b // 10 + 1
            else:
                first = next(r for r in rounds if r["round"] > 0 and r["labels_before"] >= b)
                assert at["round"] == first["round"] and at["labels_before"] >= b
            assert at["return_out"] == rounds[at["round"]]["return_out"]
