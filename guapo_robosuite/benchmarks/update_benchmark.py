"""The SAC update micro-benchmark of ``guapo dev bench train`` (:mod:`~guapo_robosuite.benchmarks.train_benchmark`).

**Update micro-benchmark** (:func:`bench_update`, in the same call as GUAPO's training): SB3's ``SAC.train`` against :func:`~guapo_robosuite.sac.fast_sac.
fast_train` on the same 71-d GUAPO-sized networks and a filled buffer, interleaved in blocks, median ms per update.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from guapo_robosuite.sac.logger import silent_logger


def _update_model(seed: int, n: int = 2048) -> Any:
    """A GUAPO-sized SAC (71-d obs, 3-d action, 256×256) with a buffer of ``n`` random transitions."""
    import gymnasium as gym
    from gymnasium import spaces
    from stable_baselines3 import SAC

    class _Spaces(gym.Env[Any, Any]):
        observation_space = spaces.Box(-np.inf, np.inf, (71,), np.float32)
        action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)

        def reset(
            self, *, seed: int | None = None, options: dict[str, Any] | None = None
        ) -> tuple[Any, dict[str, Any]]:
            return np.zeros(71, np.float32), {}

        def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
            return np.zeros(71, np.float32), 0.0, False, False, {}

    model = SAC(
        "MlpPolicy",
        _Spaces(),
        buffer_size=n,
        batch_size=256,
        learning_starts=0,
        ent_coef="auto_0.1",
        target_entropy=-3.0,
        policy_kwargs={"net_arch": [256, 256]},
        seed=seed,
        device="cpu",
    )
    model.set_logger(silent_logger())
    rng = np.random.default_rng(seed)
    buffer = model.replay_buffer
    assert buffer is not None
    for _ in range(n):
        buffer.add(
            rng.normal(size=(1, 71)).astype(np.float32), rng.normal(size=(1, 71)).astype(np.float32),
            rng.uniform(-1, 1, (1, 3)).astype(np.float32), np.array([-1.0], np.float32),
            np.array([rng.random() < 0.01]), [{"TimeLimit.truncated": False}],
        )  # fmt: skip
    return model


def bench_update(reps: int = 20, blocks: int = 5, seed: int = 0, threads: tuple[int, ...] = (1,)) -> dict[str, Any]:
    """Median ms per SAC update (batch 256): SB3 ``SAC.train`` vs ``fast_train`` (fused and reference Adam).

    The variants run interleaved in ``blocks`` blocks of ``reps`` updates each (the machine is shared), for each
    torch thread count in ``threads``.
    """
    from guapo_robosuite.sac.fast_sac import fast_train

    variants: dict[str, Callable[[Any], None]] = {
        "sb3": lambda m: m.train(1, 256),
        "fast": lambda m: fast_train(m, 1, 256),
        "fast_reference_adam": lambda m: fast_train(m, 1, 256, fused_adam=False),
    }
    old = torch.get_num_threads()
    out: dict[str, Any] = {"batch_size": 256, "reps": reps, "blocks": blocks}
    try:
        for th in threads:
            torch.set_num_threads(th)
            models = {k: _update_model(seed) for k in variants}
            for k, f in variants.items():
                for _ in range(3):
                    f(models[k])
            samples: dict[str, list[float]] = {k: [] for k in variants}
            for _ in range(blocks):
                for k, f in variants.items():
                    t = time.perf_counter()
                    for _ in range(reps):
                        f(models[k])
                    samples[k].append(1e3 * (time.perf_counter() - t) / reps)
            med = {k: statistics.median(v) for k, v in samples.items()}
            out[f"threads_{th}"] = {
                **{f"{k}_ms": v for k, v in med.items()},
                "speedup_fast_vs_sb3": med["sb3"] / med["fast"],
            }
    finally:
        torch.set_num_threads(old)
    return out
