# Frozen at commit 3441ec91e2f5de5ace632f05ebec3522bc960155 (2026-12-16): it ran against the package as it was then, and may not run on a later one
# (rerun it from `git worktree add /tmp/frozen 3441ec91e2f5`). Not linted or typed with the package:
# pyproject.toml excludes docs/results/scripts/ from ruff and mypy.
"""Issue 16 screen: GUAPO trained with the existing generalisation options, evaluated on moved boxes.

Training seeds 30+ (apart from the study's 0-4), screening evaluation seed 60000 (apart from 10000+k/20000+k).
usage: screen_gen.py NAME '{"box_placement": "random", ...}' SEEDS
"""
import csv, json, sys, time
from pathlib import Path
import torch
torch.set_num_threads(1)
from guapo_robosuite.learning.training import TrainConfig, train
from guapo_robosuite.experiments.evaluation import evaluate

VAE = "/work/studies/paper5/runs/vae/vae.pt"   # the 5-seed study's paper-budget encoder
root = Path("/work/studies/gen/runs")
name, changes, seeds = sys.argv[1], json.loads(sys.argv[2]), [int(s) for s in sys.argv[3].split(",")]
trials = int(sys.argv[4]) if len(sys.argv) > 4 else 20
for seed in seeds:
    out = root / name / f"seed{seed}"
    t0 = time.time()
    if not (out / "done").exists():
        train(TrainConfig(vae_path=VAE, detector="simulated", seed=seed, **changes), out, resume=True, progress=False)
        (out / "done").write_text("")
    prog = list(csv.DictReader(open(out / "progress.csv")))
    succ = [float(r["success"]) for r in prog]
    first = next((i + 1 for i, v in enumerate(succ) if v > 0), None)
    res = {"name": name, "seed": seed, "changes": changes, "first": first, "train_success_last10": sum(succ[-10:]) / 10,
           "train_wall_s": round(time.time() - t0)}
    for setting, kw in (("in_range", {}), ("outside", {"box_x_range_m": (-0.05, 0.10), "box_y_range_m": (-0.26, -0.20)})):
        r = evaluate("guapo", trials=trials, seed=60000, env_kwargs={"horizon": 1000, **kw}, progress=False,
                     checkpoint=out, setting="moved", detector="simulated")
        res[setting] = r["success_rate"]
        res[setting + "_entered_S_u"] = r["entered_S_u"]
    res["wall_s"] = round(time.time() - t0)
    print(json.dumps(res), flush=True)
    with open(root.parent / "results.jsonl", "a") as f:
        f.write(json.dumps(res) + "\n")
