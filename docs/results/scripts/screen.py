# Frozen at commit 339847b623bf49bbf1bc35a3bcc27bb32d304a17 (2026-12-16): it ran against the package as it was then, and may not run on a later one
# (rerun it from `git worktree add /tmp/frozen 339847b623bf`). Not linted or typed with the package:
# pyproject.toml excludes docs/results/scripts/ from ruff and mypy.
"""Screening: short GUAPO trainings over seeds and settings (training seeds only)."""
import json, sys, time
from pathlib import Path
import torch
torch.set_num_threads(1)
from guapo_robosuite.training import TrainConfig, train
from guapo_robosuite.vae import BetaVAE, VAETrainingConfig
from guapo_robosuite.vae.checkpoint import CHECKPOINT_FORMAT, CHECKPOINT_VERSION

root = Path("runs/screen")
vae = root / "random_vae.pt"
if not vae.exists():
    torch.manual_seed(0)
    cfg = VAETrainingConfig.preset("cpu")
    torch.save({"format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_VERSION,
                "state_dict": BetaVAE.from_config(cfg).state_dict(), "metadata": {"config": cfg.to_dict()}}, vae)
name = sys.argv[1]
changes = json.loads(sys.argv[2])
seeds = [int(x) for x in sys.argv[3].split(",")]
vae_path = changes.pop("vae", str(vae))
for seed in seeds:
    out = root / name / f"seed{seed}"
    if (out / "progress.csv").exists() and (out / "done").exists():
        continue
    cfg = TrainConfig(vae_path=vae_path, detector="simulated", seed=seed, **changes)
    t0 = time.time()
    res = train(cfg, out, resume=True, progress=False)
    rows = res["final"]
    import csv
    prog = list(csv.DictReader(open(out / "progress.csv")))
    succ = [float(r["success"]) for r in prog]
    first = next((i + 1 for i, v in enumerate(succ) if v > 0), None)
    rl = [round(float(r["rl_fraction"]), 2) for r in prog]
    print(json.dumps({"name": name, "seed": seed, "first": first, "succ_total": sum(succ) * cfg.episodes_per_iteration,
                      "succ": succ, "rl": rl, "wall": round(time.time() - t0)}), flush=True)
    (out / "done").write_text("")
