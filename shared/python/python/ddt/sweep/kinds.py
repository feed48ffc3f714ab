"""The kinds of cell a sweep runs, one definition each: its parameters (with their types and
defaults), the command that computes one cell in a scratch directory, and the result it keeps
(one JSON object: what the computation decides, never how long it took or where it ran, so a
cell computed anywhere is the same bytes).

The Rust cells run the ``ddt-train`` binary, not the bindings: a cell is then a process of its
own (a Ray worker or a local job holds no Rust state between cells, a crash or a kill takes one
cell with it, and ``DDT_THREADS`` sets its cores), the command is the one a person would type,
and the same binary computes the tables the project reports.
"""
import json
import math
from pathlib import Path

PATH = object()  # a parameter naming a file (relative to the grid file; its digest keys the cell)
TEACHERS = ("oracle", "stochastic", "mistake", "myopic", "skip", "equal", "none")


class Kind:
    """A kind of cell; subclasses fill in the parameters, the command and the result."""

    name = ""
    params = {}
    defaults = {}
    cpus = 1
    x = None  # the report's x axis (a key of `rows`)
    metrics = ()

    def argv(self, cell, workdir, tools, cpus):
        raise NotImplementedError

    def resume(self, cell, workdir):
        """Whether a scratch directory left by an interrupted attempt can be continued."""
        return False

    def collect(self, cell, workdir):
        raise NotImplementedError

    def rows(self, result, metric):
        """{x: value} of one cell's result for the report."""
        raise NotImplementedError


class LabelSimulate(Kind):
    """``ddt-train label simulate`` for one query strategy and one seed: the test accuracy of
    trees trained on each label budget."""

    name = "label_simulate"
    params = {"data": PATH, "strategy": ("random", "uncertain"), "seed": int, "budgets": "ints",
              "preset": ("fast", "paper")}
    defaults = {"budgets": [10, 20, 50, 100, 200], "preset": "paper"}
    x = "labels"
    metrics = ("accuracy_soft", "accuracy_argmax")

    def argv(self, cell, workdir, tools, cpus):
        p = cell.params
        return [tools["ddt_train"], "label", "simulate", "--data", cell.paths["data"],
                "--strategy", p["strategy"], "--seeds", "1", "--first-seed", str(p["seed"]),
                "--budget", ",".join(map(str, p["budgets"])), "--preset", p["preset"],
                "--threads", str(cpus), "--out", str(workdir)]

    def collect(self, cell, workdir):
        points = json.loads((Path(workdir) / "label-efficiency.json").read_text())
        keep = ("labels", "accuracy_soft", "accuracy_argmax", "selection_accuracy_soft")
        return {"points": [{k: pt.get(k) for k in keep} for pt in points]}

    def rows(self, result, metric):
        return {pt["labels"]: pt[metric] for pt in result["points"] if pt.get(metric) is not None}


class Loop(Kind):
    """``ddt-train loop cartpole`` for one teacher, query rule and seed: every round's record
    (wall times left out) and, at each label budget, the round whose agent trained on a tree of
    at least that many labels (``loop report``'s rule)."""

    name = "loop"
    params = {"teacher": TEACHERS, "query": ("random", "uncertain", "disagreement"), "seed": int,
              "budgets": "ints", "pool_seed": int, "start": ("in", "out", "both"),
              "preset": ("fast", "paper"), "per_round": int, "steps_per_round": int,
              "eval_episodes": int}
    defaults = {"budgets": [50, 100, 200], "pool_seed": 0, "start": "both", "preset": "paper",
                "per_round": 25, "steps_per_round": 61_440, "eval_episodes": 20}
    x = "labels"
    metrics = ("return_out", "return_in", "theta_star_degrees")

    def argv(self, cell, workdir, tools, cpus):
        p = cell.params
        argv = [tools["ddt_train"], "loop", "cartpole", "--seeds", "1", "--first-seed", str(p["seed"]),
                "--teacher", p["teacher"], "--query", p["query"],
                "--labels", ",".join(map(str, p["budgets"])), "--pool-seed", str(p["pool_seed"]),
                "--start", p["start"], "--preset", p["preset"], "--per-round", str(p["per_round"]),
                "--steps-per-round", str(p["steps_per_round"]),
                "--eval-episodes", str(p["eval_episodes"]), "--progress", "silent", "--out", str(workdir)]
        if self.resume(cell, workdir):
            argv.append("--resume")
        return argv

    def resume(self, cell, workdir):
        return (Path(workdir) / f"seed-{cell.params['seed']}" / "state.json").is_file()

    def collect(self, cell, workdir):
        p = cell.params
        rounds = json.loads((Path(workdir) / f"seed-{p['seed']}" / "rounds.json").read_text())
        for r in rounds:
            r.pop("seconds", None)
        at = {}
        for b in p["budgets"]:
            if p["teacher"] == "none":
                k = math.ceil(b / p["per_round"]) + 1
                r = rounds[k] if k < len(rounds) else None
            else:
                r = next((x for x in rounds if x["round"] > 0 and x["labels_before"] >= b), None)
            if r is not None:
                at[str(b)] = {"round": r["round"], "labels_before": r["labels_before"],
                              **{m: r[m] for m in self.metrics}}
        return {"rounds": rounds, "at": at}

    def rows(self, result, metric):
        return {int(b): v[metric] for b, v in result["at"].items()}


class AtariRl(Kind):
    """``python -m ddt.atari_rl run`` for one game, reward and seed (A2C, an hour a million steps
    on a core): the evaluation games' true scores and the training curve."""

    name = "atari_rl"
    params = {"game": ("breakout", "beamrider"), "reward": ("true", "soft", "argmax"), "model": str,
              "seed": int, "steps": int, "eval_episodes": int}
    defaults = {"model": "", "steps": 1_000_000, "eval_episodes": 30}
    x = None
    metrics = ("iqm", "mean")

    def argv(self, cell, workdir, tools, cpus):
        p = cell.params
        argv = [tools["python"], "-m", "ddt.atari_rl", "run", "--game", p["game"], "--reward", p["reward"],
                "--seed", str(p["seed"]), "--steps", str(p["steps"]),
                "--eval-episodes", str(p["eval_episodes"]), "--threads", str(cpus), "--out", str(workdir)]
        if p["model"]:
            argv += ["--model", p["model"]]
        return argv

    def resume(self, cell, workdir):
        return (Path(workdir) / "checkpoints").is_dir()

    def collect(self, cell, workdir):
        p = cell.params
        c = json.loads((Path(workdir) / "cells" / f"{p['game']}__{p['reward']}__seed{p['seed']}.json").read_text())
        return {"eval": c["eval"], "curve": c["curve"], "steps": c["steps"]}

    def rows(self, result, metric):
        return {"final": result["eval"][metric]}


class Reproduce(Kind):
    """``ddt-train reproduce --only cartpole|mnist``: one half of the paper's report, its cells
    in the scratch directory, which ``python -m ddt.sweep.reproduce`` gathers into one report
    directory (the report is then written from them, nothing recomputed)."""

    name = "reproduce"
    params = {"preset": ("smoke", "fast", "paper"), "only": ("cartpole", "mnist")}
    defaults = {"preset": "fast"}
    x = None
    metrics = ()

    def argv(self, cell, workdir, tools, cpus):
        p = cell.params
        return [tools["ddt_train"], "reproduce", "--preset", p["preset"], "--only", p["only"],
                "--threads", str(cpus), "--out", str(workdir)]

    def resume(self, cell, workdir):
        return (Path(workdir) / "scale.json").is_file()  # reproduce reuses its finished cells

    def collect(self, cell, workdir):
        cells = {}
        for f in sorted((Path(workdir) / "cells").glob("*.json")):
            c = json.loads(f.read_text())
            if isinstance(c, dict):
                c.pop("seconds", None)
            cells[f.stem] = c
        return {"cells": cells}

    def rows(self, result, metric):
        return {}


KINDS = {k.name: k for k in (LabelSimulate(), Loop(), AtariRl(), Reproduce())}
