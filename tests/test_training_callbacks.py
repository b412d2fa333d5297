"""``train(..., callbacks=...)`` (callbacks.py): events in order, across a resume, without changing the run;
and ``guapo dev bench train`` times the trainer through them, not by patching the training module."""

from __future__ import annotations

import ast
import csv
import inspect
from pathlib import Path
from typing import Any

import pytest
import torch

from guapo_robosuite import training
from guapo_robosuite.benchmarks import train_benchmark
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.sac.checkpoint import resolve_checkpoint
from guapo_robosuite.training import PROGRESS_COLUMNS, SACConfig, TrainConfig, train
from guapo_robosuite.training.callbacks import TrainingCallback

WALL = {"wall_time_s", "total_wall_time_s"}


def _config(vae: str, iterations: int) -> TrainConfig:
    # horizon 60: π_MB brings the tip into Ŝ_u, so π_RL decides, transitions are stored and SAC updates run
    # (on the loose tier, whose start is near enough for that)
    return TrainConfig(vae_path=vae, detector="simulated", horizon=60, iterations=iterations, episodes_per_iteration=2,
                       task="loose",
                       sac=SACConfig(learning_starts=20, batch_size=16, buffer_size=1000, net_arch=(32, 32)), seed=4)


def _rows(out: Path) -> list[dict[str, str]]:
    with open(out / "progress.csv") as f:
        return [{k: v for k, v in r.items() if k not in WALL} for r in csv.DictReader(f)]


class Recorder(TrainingCallback):
    """Every event with what identifies it, and the objects handed over."""

    def __init__(self) -> None:
        self.events: list[tuple[Any, ...]] = []
        self.genv: Any = None
        self.model: Any = None

    def on_env_made(self, genv: Any) -> None:
        self.genv = genv
        self.events.append(("env_made",))

    def on_model_built(self, model: Any) -> None:
        self.model = model
        self.events.append(("model_built", int(model.num_timesteps)))

    def on_episode_start(self, model: Any, genv: Any, episode: int) -> None:
        assert model is self.model and genv is self.genv
        self.events.append(("episode_start", episode))

    def on_episode_end(self, model: Any, genv: Any, episode: int, record: dict[str, Any]) -> None:
        assert model is self.model and genv is self.genv and record["steps"] >= 1
        self.events.append(("episode_end", episode, record["steps"]))

    def on_iteration_end(self, model: Any, iteration: int, row: dict[str, Any]) -> None:
        assert set(row) == set(PROGRESS_COLUMNS) and row["iteration"] == iteration
        self.events.append(("iteration_end", iteration, row["env_steps"]))

    def on_training_end(self, model: Any, summary: dict[str, Any]) -> None:
        self.events.append(("training_end", summary["iterations"], summary["env_steps"]))


def _expected(first_iteration: int, last_iteration: int, start_steps: int, rec: Recorder) -> list[tuple[Any, ...]]:
    """The event list a run of iterations first..last (2 episodes each) must give, with the steps ``rec`` saw."""
    ends = {e[1]: e[2] for e in rec.events if e[0] == "episode_end"}
    out: list[tuple[Any, ...]] = [("env_made",), ("model_built", start_steps)]
    steps = start_steps
    for it in range(first_iteration, last_iteration + 1):
        for k in (2 * (it - 1), 2 * (it - 1) + 1):
            out += [("episode_start", k), ("episode_end", k, ends[k])]
            steps += ends[k]
        out.append(("iteration_end", it, steps))
    out.append(("training_end", last_iteration, steps))
    return out


def test_callbacks_get_the_events_in_order_and_leave_the_run_bit_for_bit(vae_file: str, tmp_path: Path) -> None:
    full, split = tmp_path / "full", tmp_path / "split"
    train(_config(vae_file, 2), full, progress=False)  # no callbacks
    first, timers = Recorder(), train_benchmark.StepTimers()
    summary = train(_config(vae_file, 1), split, progress=False,
                    callbacks=[first, train_benchmark.TimingCallback(timers)])
    assert first.events == _expected(1, 1, 0, first)
    assert first.events[-1] == ("training_end", summary["iterations"], summary["env_steps"])
    assert timers.updates > 0 and timers.steps == summary["env_steps"]  # the benchmark's timers ran
    second = Recorder()
    train(_config(vae_file, 2), split, resume=True, progress=False, callbacks=(second,))
    assert second.events == _expected(2, 2, summary["env_steps"], second)  # episodes numbered over the whole run
    # neither the recorder nor the benchmark's timers changed the run: it equals the uninterrupted one without them
    assert _rows(split) == _rows(full) and len(_rows(full)) == 2
    a = torch.load(resolve_checkpoint(full) / "policy.pt", weights_only=True)
    b = torch.load(resolve_checkpoint(split) / "policy.pt", weights_only=True)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("bad", [object(), [TrainingCallback(), "not a callback"], "callback"])
def test_bad_callbacks_are_refused_before_anything_is_written(bad: Any, vae_file: str, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="callbacks"):
        train(_config(vae_file, 1), tmp_path / "run", progress=False, callbacks=bad)
    assert not (tmp_path / "run").exists()


def _training_module_names(tree: ast.Module) -> set[str]:
    """The names under which a module's source refers to the training module itself."""
    dotted = training.__name__
    parent, _, leaf = dotted.rpartition(".")
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == parent:
            names |= {a.asname or a.name for a in node.names if a.name == leaf}
        elif isinstance(node, ast.Import):
            names |= {a.asname or a.name for a in node.names if a.name == dotted}
    return names


def _attribute_assignments(tree: ast.Module) -> list[str]:
    """Assignments, augmented assignments, ``del``, ``setattr`` and ``delattr`` that target an attribute of the
    training module in ``tree``."""
    aliases = _training_module_names(tree) | {training.__name__}
    offences = []
    for node in ast.walk(tree):
        targets: list[ast.expr] = []
        if isinstance(node, (ast.Assign, ast.Delete)):
            targets = list(node.targets)
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("setattr", "delattr"):
            targets = [ast.Attribute(value=node.args[0], attr="?", ctx=ast.Store())] if node.args else []
        for target in targets:
            if any(isinstance(sub, ast.Attribute) and ast.unparse(sub.value) in aliases for sub in ast.walk(target)):
                offences.append(f"line {node.lineno}: {ast.unparse(node)[:100]}")
    return offences


def test_the_train_benchmark_assigns_to_no_attribute_of_the_training_module() -> None:
    """``guapo dev bench train`` once swapped ``training.make_env`` / ``build_sac`` / ``_run_episode``; it now uses
    the hooks. No assignment, ``setattr`` or ``del`` in its source may target the training module's attributes."""
    assert _attribute_assignments(ast.parse(inspect.getsource(train_benchmark))) == []
    # the check finds the old patching, in each spelling
    for src in ("from guapo_robosuite import training as t\nt.make_env, t.build_sac = 1, 2\n",
                "import guapo_robosuite.training\nguapo_robosuite.training._run_episode = 1\n",
                "from guapo_robosuite import training\nsetattr(training, 'build_sac', 1)\n"):
        assert len(_attribute_assignments(ast.parse(src))) == 1, src
