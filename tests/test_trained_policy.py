"""Watching and loading a trained run: ``load_policy(RUN).predict``, the run's recorded env, and its TensorBoard log.

One tiny SAC run (SAC acts at every step, so its updates start within the run) serves the module; real MuJoCo,
real rendering, SB3's SAC.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from guapo_robosuite.errors import ConfigError
from guapo_robosuite.experiments import TrainedPolicy, load_policy
from guapo_robosuite.sac.checkpoint import ENV_IDENTITY, read_meta, resolve_checkpoint


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from guapo_robosuite.training import SACConfig, TrainConfig, train

    run = tmp_path_factory.mktemp("trained") / "run"
    config = TrainConfig(method="sac", iterations=1, episodes_per_iteration=2, horizon=30,
                         sac=SACConfig(learning_starts=10, batch_size=16))
    train(config, run, progress=False)
    return run


def test_load_policy_acts_on_the_envs_observation_in_the_env_the_run_records(sac_run: Path) -> None:
    assert read_meta(resolve_checkpoint(sac_run))[ENV_IDENTITY] == {"robots": "Panda"}
    policy = load_policy(sac_run, horizon=12)
    try:
        assert isinstance(policy, TrainedPolicy) and policy.name == "sac" and policy.env.arm_spec.name == "Panda"
        obs = policy.reset(seed=0)
        assert obs["robot0_eye_in_hand_image"].shape == (64, 64, 3)
        actions, done, steps = [], False, 0
        while not done:
            assert policy.acting(obs) == "RL"  # SAC acts everywhere
            action = policy.predict(obs)
            actions.append(action)
            obs, reward, done, info = policy.env.step(action)
            steps += 1
        assert steps == 12
        actions_array = np.array(actions)
        assert actions_array.shape == (12, 3) and np.all(np.abs(actions_array) <= 1.0)
        assert np.ptp(actions_array, axis=0).max() > 0  # it reacts to what it observes
        again = policy.reset(seed=0)  # the same seed: the same episode, deterministic actions
        np.testing.assert_array_equal(policy.predict(again), actions_array[0])
    finally:
        policy.close()


def test_a_run_refuses_another_arm_naming_both(sac_run: Path) -> None:
    with pytest.raises(ConfigError, match=r"was trained with robots='Panda', but the env has robots='UR5e'"):
        load_policy(sac_run, robots="UR5e")


def test_tensorboard_gets_sacs_losses_alpha_and_pi_rls_share_per_iteration(sac_run: Path) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = list((sac_run / "tb").rglob("events.out.tfevents*"))
    log = EventAccumulator(str(events))
    log.Reload()
    tags = set(log.Tags()["scalars"])
    for tag in ("train/actor_loss", "train/critic_loss", "train/ent_coef", "iteration/rl_fraction", "iteration/success"):
        assert tag in tags, (tag, sorted(tags))
    (alpha,) = log.Scalars("train/ent_coef")  # one iteration: one value per tag
    assert alpha.value > 0 and np.isfinite(log.Scalars("train/critic_loss")[0].value)
    assert log.Scalars("iteration/rl_fraction")[0].value == 1.0
