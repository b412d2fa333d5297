# Frozen at commit 4eb600714ca1aae874c57634ba7f046d80b64d9c (2026-12-16): it ran against the package as it was then, and may not run on a later one
# (rerun it from `git worktree add /tmp/frozen 4eb600714ca1`). Not linted or typed with the package:
# pyproject.toml excludes docs/results/scripts/ from ruff and mypy.
"""Screen the quick preset's GUAPO with a given β-VAE over training seeds 40+ (apart from the study's), evaluated
fixed-box on screening eval seeds 50000+seed (apart from the study's 10000+k / 20000+k).
usage: screen_quick_encoder.py NAME VAE_PATH SEEDS [METHOD [ITERATIONS]]"""
import csv, json, sys, time
from pathlib import Path
import torch
torch.set_num_threads(1)
from guapo_robosuite.training import SACConfig, TrainConfig, train
from guapo_robosuite.experiments.evaluation import evaluate
from guapo_robosuite.experiments.study.preset import PRESETS

p = PRESETS["quick"]
name, vae, seeds = sys.argv[1], sys.argv[2], [int(s) for s in sys.argv[3].split(",")]
method = sys.argv[4] if len(sys.argv) > 4 else "guapo"
root = Path("/work/studies/qvae/runs")
for seed in seeds:
    out = root / name / f"{method}_seed{seed}"
    t0 = time.time()
    cfg = TrainConfig(method=method, vae_path=vae, detector="simulated", iterations=int(sys.argv[5]) if len(sys.argv) > 5 else p.iterations,
                      episodes_per_iteration=p.episodes_per_iteration, horizon=p.horizon, seed=seed, box_placement="fixed",
                      sac=SACConfig(learning_starts=p.learning_starts, batch_size=p.batch_size, buffer_size=p.buffer_size,
                                    net_arch=p.net_arch))
    train(cfg, out, resume=True, progress=False)
    t1 = time.time()
    succ = [float(r["success"]) for r in csv.DictReader(open(out / "progress.csv"))]
    ev = evaluate(method, trials=p.eval_trials, seed=50000 + seed, env_kwargs={"horizon": p.horizon}, progress=False,
                  checkpoint=str(out), setting="fixed", detector="simulated")
    res = {"name": name, "method": method, "seed": seed, "first": next((i + 1 for i, v in enumerate(succ) if v > 0), None),
           "succ": succ, "eval": ev["success_rate"], "eval_steps": ev["avg_steps_to_success"],
           "train_s": round(t1 - t0), "eval_s": round(time.time() - t1)}
    print(json.dumps(res), flush=True)
    with open(root.parent / "results.jsonl", "a") as f:
        f.write(json.dumps(res) + "\n")
