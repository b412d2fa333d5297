# Frozen at commit 5af5987529e6d058051c6924b8b8ef2ecfccecae (2026-12-16): it ran against the package as it was then, and may not run on a later one
# (rerun it from `git worktree add /tmp/frozen 5af5987529e6`). Not linted or typed with the package:
# pyproject.toml excludes docs/results/scripts/ from ruff and mypy.
"""Screen quick-preset schedules: train a method, evaluate fixed on screening eval seeds (50000+k, not the study's)."""
import json, sys, time, csv
from pathlib import Path
import torch
torch.set_num_threads(1)
from guapo_robosuite.training import TrainConfig, train
from guapo_robosuite.experiments.evaluation import evaluate

root = Path("runs/quick")
name, method, H, iters, seeds = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), [int(s) for s in sys.argv[5].split(",")]
trials = int(sys.argv[6]) if len(sys.argv) > 6 else 10
changes = json.loads(sys.argv[7]) if len(sys.argv) > 7 else {}
if "net_arch" in changes: changes["net_arch"] = tuple(changes["net_arch"])
vae = changes.pop("vae", "guapo_robosuite/models/vae.pt")
for seed in seeds:
    out = root / name / f"{method}_seed{seed}"
    t0 = time.time()
    cfg = TrainConfig(method=method, vae_path=vae, detector=changes.pop("detector", "simulated"), seed=seed, iterations=iters, horizon=H,
                      learning_starts=changes.pop("learning_starts", H), buffer_size=min(120000, iters * 2 * H), **changes)
    train(cfg, out, resume=True, progress=False)
    t1 = time.time()
    prog = list(csv.DictReader(open(out / "progress.csv")))
    succ = [float(r["success"]) for r in prog]
    ev = evaluate(method, trials=trials, seed=50000 + seed, env_kwargs={"horizon": H}, progress=False,
                  detector=None, checkpoint=str(out), setting="fixed")
    print(json.dumps({"name": name, "method": method, "seed": seed, "H": H, "iters": iters,
                      "first": next((i + 1 for i, v in enumerate(succ) if v > 0), None), "succ": succ,
                      "eval": ev["success_rate"], "eval_steps": ev["avg_steps_to_success"],
                      "train_s": round(t1 - t0), "eval_s": round(time.time() - t1)}), flush=True)
