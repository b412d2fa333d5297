"""Training (§IV-D): each method trains; checkpoints are safe and a resumed run equals an uninterrupted one."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

import guapo_robosuite  # noqa: F401  (registers PegInHole)
from guapo_robosuite.environments import make_peg_in_hole
from guapo_robosuite.errors import ConfigError, DataFileError, OutputExistsError
from guapo_robosuite.experiments.evaluation import run_episode
from guapo_robosuite.experiments.learned_methods import load_learned_method
from guapo_robosuite.sac.checkpoint import resolve_checkpoint
from guapo_robosuite.training import PROGRESS_COLUMNS, SACConfig, TrainConfig, train

torch.set_num_threads(1)
WALL = {"wall_time_s", "total_wall_time_s"}


def small(vae: str, **kw: object) -> TrainConfig:
    """A two-iteration run on the ``loose`` tier, whose start is near enough for π_MB to reach Ŝ_u within the short
    horizons below."""
    base = dict(vae_path=vae, detector="simulated", horizon=40, iterations=2, learning_starts=20, batch_size=32,
                buffer_size=1000, net_arch=(32, 32), seed=3, task="loose")
    base.update(kw)
    return TrainConfig.from_dict(base)  # flat names (TrainConfig.LEGACY_KEYS) for the nested SAC settings


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "progress.csv") as f:
        return [{k: v for k, v in r.items() if k not in WALL} for r in csv.DictReader(f)]


#: GUAPO's horizon in the tests below: π_MB needs ~40 steps to bring the tip into Ŝ_u, and no insertion happens.
GUAPO_HORIZON = 120
#: The tests that read :func:`guapo_run`, on one pytest-xdist worker so that it is trained once.
ON_THE_GUAPO_RUNS_WORKER = pytest.mark.xdist_group("training_guapo_run")


@pytest.fixture(scope="module")
def guapo_run(vae_file: str, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """``small(method="guapo", horizon=120)`` (α held until the first success, the default), trained once for the
    module: (its folder, train's result). test_each_method_trains[guapo] and the α test with the hold read it."""
    out = tmp_path_factory.mktemp("guapo-run") / "guapo"
    return out, train(small(vae_file, method="guapo", horizon=GUAPO_HORIZON), out, progress=False)


@pytest.mark.parametrize("method", [pytest.param("guapo", marks=ON_THE_GUAPO_RUNS_WORKER), "sac", "residual"])
def test_each_method_trains(method: str, vae_file: str, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    horizon = GUAPO_HORIZON if method == "guapo" else 40
    if method == "guapo":
        out, result = request.getfixturevalue("guapo_run")
    else:
        out = tmp_path / method
        result = train(small(vae_file, method=method, horizon=horizon), out, progress=False)
    assert result["iterations"] == 2 and 2 <= result["env_steps"] <= 2 * 2 * horizon
    with open(out / "progress.csv") as f:
        table = list(csv.DictReader(f))
    assert [r["iteration"] for r in table] == ["1", "2"] and list(table[0]) == list(PROGRESS_COLUMNS)
    ckpt = resolve_checkpoint(out)
    assert ckpt.name == "iter_000002"
    for name in ("meta.json", "policy.pt", "optim.pt", "replay.npz", "state.json"):
        assert (ckpt / name).is_file()
    with np.load(ckpt / "replay.npz", allow_pickle=False) as data:
        n = data["observations"].shape[0]
        assert data["observations"].shape == (n, 1, 71 if method == "guapo" else 74)
        assert np.all(np.abs(data["actions"]) <= 1.0)  # every stored transition is a π_RL decision
        if method == "guapo":  # π_MB's approach is folded away; its stretches inside decisions have γᵏ < γ
            assert 0 < n < result["env_steps"]
            assert np.all(data["discounts"] <= 0.99 + 1e-6) and np.any(data["discounts"] < 0.99 - 1e-6)
        else:
            assert n == result["env_steps"] and np.allclose(data["discounts"], 0.99)
    assert any((out / "tb").rglob("events.out.tfevents*"))
    if method == "guapo":
        assert float(table[0]["rl_fraction"]) < 1.0  # π_MB drove part of the way
    else:
        assert float(table[0]["rl_fraction"]) == 1.0


@pytest.mark.parametrize("hold", [pytest.param(True, marks=ON_THE_GUAPO_RUNS_WORKER), False])
def test_alpha_stays_at_its_initial_value_until_the_first_success(hold: bool, vae_file: str, tmp_path: Path,
                                                                   request: pytest.FixtureRequest) -> None:
    """ent_coef_hold_until_success: no insertion in 120-step episodes, so α stays 0.1; SB3's default tuning moves it."""
    cfg = small(vae_file, ent_coef_hold_until_success=hold, horizon=GUAPO_HORIZON)
    if hold:  # the default: the run of test_each_method_trains[guapo]
        assert cfg == small(vae_file, method="guapo", horizon=GUAPO_HORIZON)
        run = request.getfixturevalue("guapo_run")[0]
    else:
        run = tmp_path / "run"
        train(cfg, run, progress=False)
    optim = torch.load(resolve_checkpoint(run) / "optim.pt", weights_only=True)
    alpha = float(torch.exp(optim["log_ent_coef"]).item())
    assert (alpha == pytest.approx(0.1, rel=1e-6)) == hold, alpha


def test_resume_gives_the_same_run_bitwise(vae_file: str, tmp_path: Path) -> None:
    full, split = tmp_path / "full", tmp_path / "split"
    h = 90  # long enough for π_MB to reach Ŝ_u, so π_RL decides, transitions are stored and SAC updates run
    whole = train(small(vae_file, iterations=3, horizon=h), full, progress=False)
    train(small(vae_file, iterations=2, horizon=h), split, progress=False)
    with pytest.raises(OutputExistsError):
        train(small(vae_file, iterations=3, horizon=h), split, progress=False)
    resumed = train(small(vae_file, iterations=3, horizon=h), split, resume=True, progress=False)  # 2 → 3 iterations
    assert rows(full) == rows(split) and len(rows(full)) == 3
    # where the steps went is summed over both calls of the resumed run
    assert resumed["step_breakdown"]["steps"] == whole["step_breakdown"]["steps"] == whole["env_steps"]
    assert json.loads((resolve_checkpoint(full) / "state.json").read_text())["counters"]["n_updates"] > 0
    a, b = resolve_checkpoint(full), resolve_checkpoint(split)
    for name in ("policy.pt", "optim.pt"):
        sa = torch.load(a / name, weights_only=True)
        sb = torch.load(b / name, weights_only=True)
        if name == "policy.pt":
            assert sa.keys() == sb.keys()
            for k in sa:
                assert torch.equal(sa[k], sb[k]), k
        else:
            assert torch.equal(sa["log_ent_coef"], sb["log_ent_coef"])
            assert torch.equal(sa["torch_rng"], sb["torch_rng"])
    with np.load(a / "replay.npz") as ra, np.load(b / "replay.npz") as rb:
        for k in ra.files:
            np.testing.assert_array_equal(ra[k], rb[k])
    # resuming with another method, or a changed setting, is refused
    with pytest.raises(DataFileError, match="method"):
        train(small(vae_file, iterations=4, horizon=25, method="sac"), split, resume=True, progress=False)
    with pytest.raises(ConfigError, match="gamma"):
        train(small(vae_file, iterations=4, horizon=25, gamma=0.9), split, resume=True, progress=False)


def test_learned_method_evaluates_and_bad_checkpoints_are_refused(vae_file: str, tmp_path: Path) -> None:
    out = tmp_path / "run"
    train(small(vae_file, iterations=1, horizon=20), out, progress=False)
    env = make_peg_in_hole(task="loose", seed=0, horizon=20)  # the run's task (small)
    try:
        for setting in ("fixed", "moved"):
            method = load_learned_method("guapo", out, env, "simulated", setting=setting)
            record = run_episode(env, method, seed=1234)
            assert record["steps"] >= 1 and record["entered_S_u_hat"] is not None
            assert "perception" in record  # not localised by this tiny run: perception ran
        with pytest.raises(DataFileError, match="method"):
            load_learned_method("sac", out, env, "simulated")
        ckpt = resolve_checkpoint(out)
        meta_text = (ckpt / "meta.json").read_text()
        meta = json.loads(meta_text)
        for key, value, fragment in (("format_version", 99, "format_version"), ("format", "sb3-zip", "format"),
                                     ("vae_sha256", "0" * 64, "SHA-256")):
            (ckpt / "meta.json").write_text(json.dumps({**meta, key: value}))
            with pytest.raises(DataFileError, match=fragment):
                load_learned_method("guapo", out, env, "simulated")
        (ckpt / "meta.json").write_text(meta_text)
        (ckpt / "policy.pt").write_bytes(b"not a tensor file")
        with pytest.raises(DataFileError, match="policy.pt"):
            load_learned_method("guapo", out, env, "simulated")
    finally:
        env.close_renderers()
        env.close()
    with pytest.raises(DataFileError, match="checkpoint"):
        load_learned_method("guapo", tmp_path / "nowhere", None, "simulated")  # type: ignore[arg-type]


def test_config_validation_names_the_field() -> None:
    with pytest.raises(ConfigError, match="gamma"):
        TrainConfig().replace(gamma=1.5)
    with pytest.raises(ConfigError, match="method"):
        TrainConfig(method="ppo")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="net_arch"):
        TrainConfig(sac=SACConfig(net_arch=()))
    assert TrainConfig.from_dict(TrainConfig().to_dict()) == TrainConfig()


@pytest.mark.slow
def test_guapo_learns_to_insert_with_the_simulated_detector(vae_file: str, tmp_path: Path) -> None:
    """A small budget (12 × 2 episodes of ≤ 400 steps): GUAPO inserts, closes the loop, and keeps inserting. On
    ``loose`` (its near start fits 400 steps; the paper tier's far start and finer π_RL take a longer budget:
    docs/results/paper_tier_screen.md)."""
    cfg = TrainConfig(vae_path=vae_file, task="loose", detector="simulated", iterations=12, horizon=400, seed=1)
    result = train(cfg, tmp_path / "slow", progress=False)
    table = rows(tmp_path / "slow")
    successes = [float(r["success"]) for r in table]
    assert result["goal_localized"]
    assert sum(successes[-4:]) >= 2.0, successes


def test_pink_exploration_noise_is_seeded_and_correlated_in_time() -> None:
    """exploration_noise="pink": ε per episode from its seed, unit variance per axis, strongly correlated step to step."""
    from guapo_robosuite.training.episode import exploration_noise

    cfg = TrainConfig(horizon=1000, sac=SACConfig(exploration_noise="pink"))
    a, b, c = (exploration_noise(cfg, s) for s in (1, 1, 2))
    assert a is not None and b is not None and c is not None and a.shape == (1000, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_allclose(a.std(axis=0), 1.0, atol=0.35)
    lag1 = [np.corrcoef(a[:-1, j], a[1:, j])[0, 1] for j in range(3)]
    assert min(lag1) > 0.5, lag1  # white noise would give ~0
    assert exploration_noise(TrainConfig(sac=SACConfig(exploration_noise="white")), 1) is None  # white: SAC's own sampling


@pytest.mark.parametrize("noise", ["uniform", "white", "pink"])
def test_guapo_dev_explore_draws_the_random_actions_of_its_noise(noise: str) -> None:
    """``guapo dev explore --noise``: actions in [−1, 1]; uniform ones with E|a| = 1/2, tanh of a unit Gaussian with
    E|tanh z| ≈ 0.556; the i.i.d. kinds uncorrelated from step to step, the pink one strongly correlated, and the
    uniform stream the one ``rng.uniform(-1, 1, 3)`` per step gives (the committed explore/ figures)."""
    from guapo_robosuite.benchmarks.exploration import _random_actions

    rng = np.random.default_rng(0)
    action = _random_actions(noise, rng, 5000)
    a = np.array([action(t) for t in range(5000)])  # (5000, 3)
    assert a.shape == (5000, 3) and np.all(np.abs(a) <= 1.0)
    assert np.abs(a).mean() == pytest.approx(0.5 if noise == "uniform" else 0.556, abs=0.03)
    lag1 = min(np.corrcoef(a[:-1, j], a[1:, j])[0, 1] for j in range(3))
    assert (lag1 > 0.5) if noise == "pink" else (abs(lag1) < 0.05), lag1
    if noise == "uniform":
        again = np.random.default_rng(0)
        np.testing.assert_array_equal(a[:10], [again.uniform(-1.0, 1.0, 3) for _ in range(10)])


@pytest.mark.parametrize("task", ["loose", "paper", "tight"])
def test_guapo_dev_explore_moves_the_peg_with_the_training_pi_mb_of_its_task(task: str) -> None:
    """The diagnostic's π_MB is the one GUAPO trains with on the task (its alignment tolerances: 4 mm on ``loose``,
    0.25 mm on ``tight``), with the cone slope the diagnostic was given."""
    from guapo_robosuite.benchmarks.exploration import ExplorationConfig, exploration_attractor
    from guapo_robosuite.environments.tasks import task_config
    from guapo_robosuite.training.build import attractor_for

    env_config = task_config(task)
    trained = attractor_for(TrainConfig(vae_path="", task=task), env_config).config
    assert exploration_attractor(ExplorationConfig(task=task), env_config) == trained
    steep = exploration_attractor(ExplorationConfig(task=task, funnel_slope=2.0), env_config)
    assert steep == trained.replace(funnel_slope=2.0) and steep.xy_align_tol_m == env_config.attractor_xy_align_tol_m


def test_without_a_vae_path_the_run_uses_the_encoder_shipped_with_the_package(tmp_path: Path) -> None:
    from guapo_robosuite.models import default_vae_path

    out = tmp_path / "run"
    train(small("", method="sac", iterations=1, horizon=20, learning_starts=10), out, progress=False)
    assert (out / "vae.pt").read_bytes() == default_vae_path().read_bytes()


def test_a_run_trains_on_its_robot_and_records_it(vae_file: str, tmp_path: Path) -> None:
    """TrainConfig.robot picks the arm (a 7-joint one; a 6-joint arm is refused naming the choices), the checkpoint
    records it, and its evaluation on another arm is refused naming both."""
    with pytest.raises(ConfigError, match="robot.*Panda.*Sawyer"):
        small(vae_file, robot="UR5e")
    out = tmp_path / "sawyer"
    train(small(vae_file, iterations=1, horizon=5, robot="Sawyer"), out, progress=False)
    meta = json.loads((resolve_checkpoint(out) / "meta.json").read_text())
    assert meta["config"]["robot"] == "Sawyer" and meta["env"]["robots"] == "Sawyer"
    env = make_peg_in_hole(seed=0, horizon=5)  # the Panda
    try:
        with pytest.raises(ConfigError, match="Sawyer.*Panda|Panda.*Sawyer"):
            load_learned_method("guapo", out, env, "simulated")
    finally:
        env.close_renderers()
        env.close()
    assert TrainConfig.from_dict({k: v for k, v in small(vae_file).to_dict().items() if k != "robot"}).robot == "Panda"
