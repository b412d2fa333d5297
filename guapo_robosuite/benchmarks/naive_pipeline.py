"""The naive pipeline that ``guapo dev bench train`` measures GUAPO against
(:mod:`~guapo_robosuite.benchmarks.train_benchmark`).

**Naive pipeline** (:func:`bench_naive`, measured in the same call as GUAPO): what a user would write first — stock SB3
``SAC("MultiInputPolicy")`` on robosuite's own ``GymWrapper(env, keys=["robot0_joint_vel",
"robot0_eye_in_hand_image"], flatten_obs=False)`` around ``robosuite.make("PegInHole", robots="Panda",
lean_control=False, lean_wrist_render=False)`` (robosuite's OSC path and renderer), SB3's default ``NatureCNN``
trained end to end on the raw 64×64 wrist images, SB3 defaults otherwise (batch 256, one update per step), the
same ``learning_starts`` and a buffer sized to the run, with the same torch thread count as GUAPO.
The training benchmark's ``ratio_vs_naive`` = GUAPO's update-phase steps/s ÷ the naive pipeline's update-phase steps/s.
"""

from __future__ import annotations

import time
from typing import Any

import torch

from guapo_robosuite.keys import JOINT_VEL_KEY, WRIST_IMAGE_KEY
from guapo_robosuite.sac.logger import silent_logger

NAIVE_KEYS: tuple[str, ...] = (JOINT_VEL_KEY, WRIST_IMAGE_KEY)


#: The task tier both training benchmarks run on: ``loose``, the committed studies' task (the figures of
#: docs/benchmarks.md), where π_MB brings the tip into Ŝ_u in about 40 steps, so short runs reach SAC's updates.
BENCH_TASK = "loose"


def bench_naive(steps: int, seed: int, learning_starts: int, torch_threads: int) -> dict[str, Any]:
    """Stock SB3 SAC("MultiInputPolicy") + robosuite GymWrapper on raw wrist images (module docstring)."""
    from robosuite.wrappers import GymWrapper
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from guapo_robosuite.environments.make import make_peg_in_hole

    raw = make_peg_in_hole(task=BENCH_TASK, lean_control=False, lean_wrist_render=False, seed=seed)  # robosuite.make
    old_threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    try:
        env = GymWrapper(raw, keys=list(NAIVE_KEYS), flatten_obs=False)
        model = SAC(
            "MultiInputPolicy",
            env,
            buffer_size=steps + 1,
            learning_starts=learning_starts,
            seed=seed,
            device="cpu",
            verbose=0,
        )

        model.set_logger(silent_logger())  # SB3's own would leave an empty SB3-<date> folder in the temp dir

        class StepClock(BaseCallback):
            def __init__(self) -> None:
                super().__init__()
                self.times: list[float] = []

            def _on_step(self) -> bool:
                self.times.append(time.perf_counter())
                return True

        clock = StepClock()
        t = time.perf_counter()
        model.learn(total_timesteps=steps, callback=clock)
        wall = time.perf_counter() - t
    finally:
        torch.set_num_threads(old_threads)
        raw.close_renderers()
        raw.close()
    # clock.times[i] is taken after env step i+1 (SB3 trains after the step's callback, before the next step)
    times = clock.times
    k = learning_starts  # times[k] ends the first step after the first update
    up = (len(times) - 1 - k) / (times[-1] - times[k]) if len(times) - 1 > k and times[-1] > times[k] else None
    return {
        "env_steps": len(times),
        "learning_starts": learning_starts,
        "torch_threads": torch_threads,
        "steps_per_s": len(times) / wall if wall > 0 else None,
        "update_phase_steps_per_s": up,
        "update_phase_steps": max(0, len(times) - 1 - k),
        "wall_s": wall,
        "policy": "SAC('MultiInputPolicy'), NatureCNN on raw 64x64 wrist images, robosuite GymWrapper",
    }
