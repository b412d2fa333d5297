# Frozen at commit e4935eebfe402c62cd855218b2b19161992bb0df (2026-12-16): it ran against the package as it was then, and may not run on a later one
# (rerun it from `git worktree add /tmp/frozen e4935eebfe40`). Not linted or typed with the package:
# pyproject.toml excludes docs/results/scripts/ from ruff and mypy.
"""Generalisation screen: trained GUAPO runs on moved boxes, in range and outside it (screening seeds 60000+)."""
import json, sys, torch
torch.set_num_threads(1)
from guapo_robosuite.experiments.evaluation import evaluate
for run in sys.argv[1:]:
    for name, kw in (("in_range", {}), ("outside", {"box_x_range_m": (-0.05, 0.10), "box_y_range_m": (-0.26, -0.20)})):
        r = evaluate("guapo", trials=30, seed=60000, env_kwargs={"horizon": 1000, **kw}, progress=False,
                     checkpoint=run, setting="moved", detector="simulated")
        eps = r["episodes"]
        print(json.dumps({"run": run, "setting": name, "success": r["success_rate"], "steps": r["avg_steps_to_success"],
                          "final_tip_to_hole_cm": sorted(round(100 * e.get("final_tip_to_hole_m", 0), 2) for e in eps if not e["success"])[:10]}), flush=True)
