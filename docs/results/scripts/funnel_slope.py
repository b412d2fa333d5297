# Frozen at commit c4334c48f35ba43795c56484867ec14f64215f21 (2026-12-24): it ran against the package as it was then, and may not run on a later one
# (rerun it from `git worktree add /tmp/frozen c4334c48f35b`). Not linted or typed with the package:
# pyproject.toml excludes docs/results/scripts/ from ruff and mypy.
"""Calibration screen 7's funnel-slope runs: the scripted rows with pi_MB's AttractorConfig fields replaced.

Usage: python funnel_slope.py TASK TRIALS ROWS ATTRACTOR_JSON [SEED] [ENV_JSON], e.g.
    python funnel_slope.py paper 30 mb-rand-dope '{"funnel_slope": 0.05}' 500
"""
import sys, json, time
import guapo_robosuite
import guapo_robosuite.experiments.evaluation as ev
from guapo_robosuite.environments import tasks
from guapo_robosuite.experiments.statistics import clopper_pearson
task, trials, methods, att = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(","), json.loads(sys.argv[4])
seed = int(sys.argv[5]) if len(sys.argv) > 5 else 500
extra = json.loads(sys.argv[6]) if len(sys.argv) > 6 else {}
orig = tasks.task_attractor_config
ev.task_attractor_config = lambda c, base=None: orig(c, base).replace(**att)
for m in methods:
    t = time.time()
    r = ev.evaluate(m, trials=trials, seed=seed, env_kwargs={"task": task, "use_wrist_camera": False, **extra}, progress=False)
    k = round(r["success_rate"] * trials)
    lo, hi = clopper_pearson(k, trials)
    print(task, m, att, extra, "success %d/%d [%.0f-%.0f] steps %s  (%.0fs)" % (k, trials, 100*lo, 100*hi, r["avg_steps_to_success"], time.time()-t), flush=True)
