# Frozen at commit 86f72bc716a594201ba4d863fe7835cbb19b8557 (2026-12-24): it ran against the package as it was then, and may not run on a later one
# (rerun it from `git worktree add /tmp/frozen 86f72bc716a5`). Not linted or typed with the package:
# pyproject.toml excludes docs/results/scripts/ from ruff and mypy.
"""The out-of-range yaw of the study's generalisation group (``StudyPreset.generalisation_box_yaw_range_rad``, 0.45–0.75
rad) against the training yaw (±π/8), on the ``loose`` and ``paper`` tiers: does the env place the box there, does
perception still work, and does a scripted method still insert there?

1. Perception only, N resets per (tier, yaw range, detector): hole-estimate error, how often Ŝ_u ⊇ S_u, failures.
2. MB-DOPE (simulated detector) and MB-Perfect, M evaluation trials each.

Episode seeds are the out-of-range group's of seed index 0 (``episode_seed(20000, i)``). Usage (about 4 minutes on
2 cores)::

    MUJOCO_GL=egl python docs/results/scripts/yaw_probe.py 20 4
"""

import json
import math
import sys

import numpy as np

from guapo_robosuite.environments.make import make_peg_in_hole
from guapo_robosuite.environments.perception import EnvPerception
from guapo_robosuite.experiments.evaluation import episode_seed, evaluate
from guapo_robosuite.perception.metrics import trial_record

SEED = 20000
RANGES = (("train", (-math.pi / 8, math.pi / 8)), ("outside", (0.45, 0.75)))
TASKS = ("loose", "paper")


def perception_rows(n: int) -> None:
    for task in TASKS:
        for label, yaw in RANGES:
            env = make_peg_in_hole(task=task, box_yaw_range_rad=yaw)
            try:
                for detector in ("simulated", "learned"):
                    per = EnvPerception(env, detector)
                    recs, yaws = [], []
                    for i in range(n):
                        s = episode_seed(SEED, i)
                        env.reseed(s)
                        env.reset()
                        per.reseed(s)
                        recs.append(trial_record(per.estimate(env), env.hole_pos_world, env.S_u))
                        yaws.append(env.box_yaw_rad)
                    err = [r["hole_error_cm"] for r in recs if not r["failed"]]
                    print(json.dumps({"perception": detector, "task": task, "yaw": label,
                                      "yaw_seen_rad": [round(min(yaws), 3), round(max(yaws), 3)],
                                      "failures": n - len(err), "covered": sum(r["covered"] for r in recs),
                                      "hole_error_cm_mean": round(float(np.mean(err)), 2),
                                      "hole_error_cm_median": round(float(np.median(err)), 2),
                                      "hole_error_cm_max": round(float(np.max(err)), 2), "n": n}), flush=True)
            finally:
                env.close()


def episode_rows(m: int) -> None:
    for task in TASKS:
        for label, yaw in RANGES:
            for method in ("mb-dope", "mb-perfect"):
                r = evaluate(method, trials=m, seed=SEED, env_kwargs={"task": task, "box_yaw_range_rad": yaw},
                             progress=False)
                eps = r["episodes"]
                print(json.dumps({"method": method, "task": task, "yaw": label,
                                  "success": f"{sum(e['success'] for e in eps)}/{len(eps)}",
                                  "entered_S_u": r["entered_S_u"],
                                  "final_tip_to_hole_cm": [round(100 * e["final_tip_to_hole_m"], 1) for e in eps],
                                  "yaw_rad": [round(e["box_yaw_rad"], 2) for e in eps]}), flush=True)


if __name__ == "__main__":
    perception_rows(int(sys.argv[1]))
    episode_rows(int(sys.argv[2]))
