# Frozen at commit 21ce1fcfddf89ccb812d43c5828ea67a969f9e61 (2026-12-16): it ran against the package as it was then, and may not run on a later one
# (rerun it from `git worktree add /tmp/frozen 21ce1fcfddf8`). Not linted or typed with the package:
# pyproject.toml excludes docs/results/scripts/ from ruff and mypy.
"""Why does a GUAPO policy trained at one box pose fail on new poses? (issue 16)

Replays moved-box evaluation trials of trained runs, step by step, and records per step who acts (π_MB / π_RL),
the peg tip relative to the true hole opening (world frame, mm), whether the tip is in Ŝ_u / S_u, π_RL's
deterministic action, and a linear probe's estimate of the tip-to-opening offset read from π_RL's own
observation (β-VAE μ of the wrist frame + joint velocities).

* Replay: the episode is run exactly as ``experiments.evaluation.run_episode`` runs it (env.reseed(episode_seed),
  reset, policy reset, method.setup(env, episode_seed), then act until done), with the method built by
  ``make_method(..., setting="moved")`` on an env made as the study's evaluation makes it (wrist camera, horizon
  1000). The episode seeds are read from the first run's job record (``result.moved.episodes[k].episode_seed``,
  evaluation seed 10000 + job seed). This is a diagnosis: the trials were picked by their recorded outcome, and
  nothing here is tuned on them. For the first run the replay is checked against the record (success, steps,
  rl_steps, final tip-to-hole distance); the other runs get the *same* episode seeds, hence the same box pose,
  start pose and perception draw (box pose checked), but their outcome on it was never recorded.
* π_RL's input and output are captured by a thin proxy around the SAC actor (its ``predict`` is called unchanged),
  so the recorded action is the executed one and the episode is unchanged.
* Probe: ``latent_probe.collect_probe_frames`` at a training-side seed (default 200; random box poses), encoded
  with the run's frozen encoder (all runs share vae.pt, SHA-256 checked by the loader), scored with
  ``latent_probe.fit_and_score`` (held-out poses), then refitted on all probe frames with the alpha it chose and
  applied to each π_RL step's observation.

Outputs per (run, trial) under ``--out``: ``<run>_t<trial>.json`` (per-step series + summary), ``<run>_t<trial>_path.png``
(top view of the tip path and the probe's estimate vs truth over time), ``<run>_t<trial>_wrist.png`` (wrist frames
along the π_RL stretch); ``probe.json``; and a GIF (the video tool's ``annotate``/``encode_gif`` on the replayed
episode) for ``--video-trial`` of the first run.

    PYTHONPATH=. MUJOCO_GL=egl OMP_NUM_THREADS=1 python docs/results/scripts/diagnose_moved.py \\
        --study /work/studies/paper5 --runs guapo-seed1 guapo-moving-box-seed0 --trials 0 10 6 --video-trial 10
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np


class _ActorProxy:
    """Forwards ``predict`` to the SAC actor and keeps the last (observation, action)."""

    def __init__(self, actor: Any) -> None:
        self.actor = actor
        self.last_obs: np.ndarray | None = None
        self.last_action: np.ndarray | None = None

    def predict(self, obs: Any, deterministic: bool = True) -> Any:
        out = self.actor.predict(obs, deterministic=deterministic)
        self.last_obs = np.asarray(obs, dtype=np.float64).copy()
        self.last_action = np.asarray(out[0], dtype=np.float64).reshape(3).copy()
        return out


def fit_probe(encoder: Any, seed: int, poses: int, frames_per_pose: int, max_steps: int) -> tuple[Any, dict[str, Any]]:
    from guapo_robosuite.experiments.latent_probe import (
        ProbeConfig,
        _ridge_fit,
        collect_probe_frames,
        fit_and_score,
    )

    cfg = ProbeConfig(box_poses=poses, frames_per_pose=frames_per_pose, max_steps_per_target=max_steps, seed=seed)
    t0 = time.perf_counter()
    frames = collect_probe_frames(cfg)
    mu = np.asarray(encoder(frames["images"], frames["joint_vel"].astype(np.float32)), dtype=np.float64)
    X = np.concatenate([mu, frames["joint_vel"]], axis=1)
    rng = np.random.default_rng(seed + 1)
    n_test = min(poses - 1, max(1, int(round(cfg.test_fraction * poses))))
    test_poses = np.sort(rng.choice(poses, size=n_test, replace=False))
    score = fit_and_score(X, frames["offset_m"], frames["pose"], test_poses)
    model = _ridge_fit(X, frames["offset_m"], score["ridge_alpha"])  # refit on every probe pose
    off = frames["offset_m"] * 1000
    info = {"settings": cfg.to_dict(), "test_poses": test_poses.tolist(), "seconds": round(time.perf_counter() - t0, 1),
            "offset_range_mm": {"min": off.min(0).round(1).tolist(), "max": off.max(0).round(1).tolist()}, **score}
    return model, info


def replay(env: Any, method: Any, seed: int, probe: Any, video_stride: int | None) -> tuple[dict[str, Any], list, list]:
    """One trial as evaluation.run_episode runs it, with per-step logging."""
    from guapo_robosuite.experiments.latent_probe import _ridge_predict
    from guapo_robosuite.experiments.videos import active_controller, annotate
    from guapo_robosuite.keys import WRIST_IMAGE_KEY

    policy = method.policy
    proxy = _ActorProxy(policy.actor)
    policy.actor = proxy
    env.reseed(seed)
    env.reset()
    policy.reset()
    method.last_estimate = None
    method.setup(env, seed)
    obs = env._get_observations(force_update=True)
    hole = env.hole_pos_world.copy()
    s_hat = env.S_u_hat
    view = env.global_view() if video_stride else None
    frames: list = []
    if view is not None:
        frames.append(annotate(env, view, view.image, obs[WRIST_IMAGE_KEY], active_controller(method, obs), 0))
    steps: list[dict[str, Any]] = []
    wrist: list[tuple[int, np.ndarray]] = []
    done, info, t = False, env.task_info(), 0
    while not done:
        tip = env.peg_tip_pos_world.copy()
        who = active_controller(method, obs)
        proxy.last_obs = None
        image = np.asarray(obs[WRIST_IMAGE_KEY], dtype=np.uint8)
        action = policy.predict(obs)
        rec: dict[str, Any] = {
            "t": t, "who": who, "tip_rel_mm": ((tip - hole) * 1000).round(2).tolist(),
            "in_S_u": bool(env.S_u.contains(tip)), "in_S_u_hat": bool(s_hat.contains(tip)),
            "action": np.round(action, 3).tolist(),
        }
        if proxy.last_obs is not None:
            rec["a_rl"] = proxy.last_action.round(3).tolist()
            rec["probe_mm"] = (_ridge_predict(probe, proxy.last_obs[None])[0] * 1000).round(2).tolist()
            wrist.append((t, image))
        steps.append(rec)
        obs, _, done, info = env.step(action)
        t += 1
        if view is not None and (t % video_stride == 0 or done):
            outcome = ("success" if info["is_success"] else "time out") if done else None
            frames.append(annotate(env, view, env.render_global(), obs[WRIST_IMAGE_KEY], active_controller(method, obs), t, outcome))
    policy.actor = proxy.actor
    est = method.last_estimate
    summary = {
        "episode_seed": seed, "success": bool(info["is_success"]), "steps": t,
        "rl_steps": sum(s["who"] == "RL" for s in steps),
        "final_tip_to_hole_m": float(np.linalg.norm(env.peg_tip_pos_world - hole)),
        "final_tip_rel_mm": ((env.peg_tip_pos_world - hole) * 1000).round(2).tolist(),
        "box_pos_world": env.box_pos_world.tolist(), "box_yaw_rad": float(env.box_yaw_rad),
        "hole_world": hole.tolist(),
        "S_u_half_mm": (env.S_u.half_extents_m * 1000).round(1).tolist(),
        "S_u_hat": {"center_rel_mm": ((s_hat.center_world - hole) * 1000).round(2).tolist(),
                    "half_mm": (s_hat.half_extents_m * 1000).round(1).tolist(), "yaw_rad": s_hat.yaw_rad,
                    "corners_rel_mm": ((s_hat.corners_world() - hole) * 1000).round(1).tolist()},
        "mu_hole_rel_mm": None if est is None else ((np.asarray(est.mu_hole_world) - hole) * 1000).round(2).tolist(),
    }
    return {"summary": summary, "steps": steps}, wrist, frames


def stats(series: dict[str, Any]) -> dict[str, Any]:
    """Numbers for the write-up: the hand-over point, where π_RL went, how the probe tracked."""
    steps = series["steps"]
    rl = [s for s in steps if s["who"] == "RL"]
    out: dict[str, Any] = {"rl_steps": len(rl), "mb_steps": len(steps) - len(rl)}
    if not rl:
        return out
    first = rl[0]
    tip = np.array([s["tip_rel_mm"] for s in rl])
    est = np.array([s["probe_mm"] for s in rl])
    a = np.array([s["a_rl"] for s in rl])
    lat = np.linalg.norm(tip[:, :2], axis=1)
    err = est - tip
    # hand-backs: RL -> MB transitions (π_RL left Ŝ_u)
    whos = [s["who"] for s in steps]
    handbacks = sum(1 for i in range(1, len(whos)) if whos[i - 1] == "RL" and whos[i] == "MB")
    out.update({
        "first_rl_step": first["t"], "tip_at_handover_mm": first["tip_rel_mm"],
        "lateral_at_handover_mm": round(float(np.linalg.norm(first["tip_rel_mm"][:2])), 1),
        "rl_lateral_mm": {"median": round(float(np.median(lat)), 1), "min": round(float(lat.min()), 1),
                          "max": round(float(lat.max()), 1)},
        "rl_tip_mean_mm": tip.mean(0).round(1).tolist(), "rl_tip_std_mm": tip.std(0).round(1).tolist(),
        "rl_height_mm": {"median": round(float(np.median(tip[:, 2])), 1), "min": round(float(tip[:, 2].min()), 1)},
        "frac_rl_steps_in_S_u": round(float(np.mean([s["in_S_u"] for s in rl])), 3),
        "a_rl_mean": a.mean(0).round(3).tolist(), "a_rl_abs_mean": np.abs(a).mean(0).round(3).tolist(),
        "handbacks_to_MB": handbacks,
        "probe_err_lateral_mm": {"rmse": round(float(np.sqrt(np.mean(np.sum(err[:, :2] ** 2, 1)))), 1),
                                 "median": round(float(np.median(np.linalg.norm(err[:, :2], axis=1))), 1)},
        "probe_err_z_mm_rmse": round(float(np.sqrt(np.mean(err[:, 2] ** 2))), 1),
        "true_lateral_rms_mm": round(float(np.sqrt(np.mean(lat**2))), 1),
    })
    # correlation of probe estimate and truth per lateral axis, where the truth varies
    for i, ax in enumerate("xy"):
        if tip[:, i].std() > 1e-6 and est[:, i].std() > 1e-6:
            out[f"probe_corr_{ax}"] = round(float(np.corrcoef(tip[:, i], est[:, i])[0, 1]), 3)
    # inside S_u only (where the probe was fitted: |dx|,|dy| <= 15 mm, 0 <= dz <= 40 mm)
    inside = (np.abs(tip[:, 0]) <= 15) & (np.abs(tip[:, 1]) <= 15) & (tip[:, 2] >= 0) & (tip[:, 2] <= 40)
    out["rl_steps_in_probe_range"] = int(inside.sum())
    if inside.any():
        e = err[inside]
        out["probe_err_lateral_mm_in_range_rmse"] = round(float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, 1)))), 1)
    return out


def plot_path(path: Path, series: dict[str, Any], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = series["summary"]
    steps = series["steps"]
    tip = np.array([x["tip_rel_mm"] for x in steps])
    rl = np.array([x["who"] == "RL" for x in steps])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.2), dpi=80)
    from matplotlib.patches import Polygon, Rectangle

    sh = s["S_u_hat"]
    cy, sy = np.cos(sh["yaw_rad"]), np.sin(sh["yaw_rad"])
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.array(sh["half_mm"][:2])
    hv = local @ np.array([[cy, sy], [-sy, cy]]) + np.array(sh["center_rel_mm"][:2])
    ax.add_patch(Polygon(hv, fill=False, ec="tab:blue", lw=1.5, label="Ŝ_u"))
    hx, hy = s["S_u_half_mm"][:2]
    ax.add_patch(Rectangle((-hx, -hy), 2 * hx, 2 * hy, fill=False, ec="k", lw=1, ls="--", label="S_u"))
    ax.add_patch(Rectangle((-15, -15), 30, 30, fill=False, ec="0.5", lw=0.8, ls=":"))  # hole (30 mm square)
    clear = 3.0  # (hole width − peg diameter) / 2, mm: the tip must be this close (x and y) to go in
    ax.add_patch(Rectangle((-clear, -clear), 2 * clear, 2 * clear, fill=False, ec="m", lw=0.8))
    ax.plot(0, 0, "k+", ms=10)
    ax.plot(tip[~rl, 0], tip[~rl, 1], ".", color="tab:green", ms=2, label="π_MB acts")
    ax.plot(tip[rl, 0], tip[rl, 1], "-", color="tab:red", lw=0.5, alpha=0.7)
    ax.plot(tip[rl, 0], tip[rl, 1], ".", color="tab:red", ms=2, label="π_RL acts")
    if rl.any():
        f = tip[rl][0]
        ax.plot(f[0], f[1], "o", mfc="none", mec="m", ms=9, label="hand-over")
        est = np.array([x["probe_mm"] for x in steps if "probe_mm" in x])
        ax.plot(est[:, 0], est[:, 1], ".", color="tab:orange", ms=1.5, alpha=0.6, label="probe estimate")
    mu = s["mu_hole_rel_mm"]
    if mu is not None:
        ax.plot(mu[0], mu[1], "bx", ms=8, label="μ̂_hole")
    lim = max(30.0, float(np.max(np.abs(hv))) + 5)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("tip x − opening x (mm, world)")
    ax.set_ylabel("tip y − opening y (mm, world)")
    ax.set_title(f"{title}: top view (dotted: hole, magenta: ±3 mm)", fontsize=9)
    ax.legend(fontsize=6, loc="upper right")
    ts = np.array([x["t"] for x in steps])
    for i, (ax_name, col) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"))):
        bx.plot(ts, tip[:, i], color=col, lw=0.8, label=f"true d{ax_name}")
        if rl.any():
            e = np.array([x["probe_mm"][i] for x in steps if "probe_mm" in x])
            bx.plot(ts[rl], e, ".", color=col, ms=1.2, alpha=0.6, label=f"probe d{ax_name}")
    bx.set_ylim(-80, 120)
    if len(steps) > 200:  # long (failed) episodes: the first 100 steps linear, the stall compressed
        bx.set_xscale("symlog", linthresh=100)
        bx.set_xlabel("step (linear to 100, log beyond)")
    else:
        bx.set_xlabel("step")
    bx.set_xlim(0, len(steps))
    bx.set_ylabel("tip − opening (mm)")
    bx.set_title("true offset (lines) vs probe on π_RL's input (dots)", fontsize=9)
    bx.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def contact_sheet(path: Path, wrist: list, series: dict[str, Any], n: int = 8, scale: int = 2) -> None:
    from PIL import Image, ImageDraw

    if not wrist:
        return
    by_t = {x["t"]: x for x in series["steps"]}
    # the first π_RL steps (where a working π_RL moves) and then a few spread over the rest of the stretch
    early = [0, 1, 2, 4, 8, 16]
    idx = np.unique(np.array([i for i in early if i < len(wrist)]
                             + np.linspace(0, len(wrist) - 1, max(2, n - len(early))).round().astype(int).tolist()))
    tiles = []
    for i in idx:
        t, img = wrist[i]
        tile = Image.fromarray(img).resize((64 * scale, 64 * scale), Image.Resampling.NEAREST)
        canvas = Image.new("RGB", (64 * scale, 64 * scale + 30), (255, 255, 255))
        canvas.paste(tile, (0, 0))
        d = ImageDraw.Draw(canvas)
        r, e = by_t[t]["tip_rel_mm"], by_t[t]["probe_mm"]
        d.text((2, 64 * scale + 1), f"t={t} d=({r[0]:.0f},{r[1]:.0f},{r[2]:.0f})", fill=(0, 0, 0))
        d.text((2, 64 * scale + 15), f"probe ({e[0]:.0f},{e[1]:.0f},{e[2]:.0f})", fill=(200, 80, 0))
        tiles.append(np.asarray(canvas))
    Image.fromarray(np.concatenate(tiles, axis=1)).save(path, optimize=True)


def yaw_table(study: Path, jobs: list[str]) -> dict[str, Any]:
    """Recorded moved-box outcomes of fixed-pose runs against |Δyaw| (new yaw − training yaw, folded to the box's
    90° symmetry) and the lateral box displacement from the training pose: read from the job records, nothing run."""
    import math

    out: dict[str, Any] = {}
    for job in jobs:
        ck = sorted((study / "runs" / job / "run" / "checkpoints").iterdir())[-1]
        bp = json.loads((ck / "state.json").read_text()).get("box_pose")
        if bp is None:
            continue
        eps = json.loads((study / "jobs" / f"{job}.json").read_text())["result"]["moved"]["episodes"]
        rows = []
        for e in eps:
            d = (e["box_yaw_rad"] - bp[3] + math.pi / 4) % (math.pi / 2) - math.pi / 4
            rows.append((abs(d), math.hypot(e["box_pos_world"][0] - bp[0], e["box_pos_world"][1] - bp[1]), bool(e["success"])))
        yb = {f"[{lo},{hi})": [sum(r[2] for r in rows if lo <= r[0] < hi), sum(lo <= r[0] < hi for r in rows)]
              for lo, hi in ((0.0, 0.1), (0.1, 0.2), (0.2, 0.3), (0.3, 0.8))}
        xb = {f"[{lo},{hi})": [sum(r[2] for r in rows if lo <= r[1] < hi), sum(lo <= r[1] < hi for r in rows)]
              for lo, hi in ((0.0, 0.04), (0.04, 0.08), (0.08, 1.0))}
        out[job] = {"train_box_pose": bp, "success_rate": sum(r[2] for r in rows) / len(rows),
                    "successes_by_abs_dyaw_rad": yb, "successes_by_box_shift_m": xb}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--study", default="/work/studies/paper5")
    ap.add_argument("--runs", nargs="+", default=["guapo-seed1", "guapo-moving-box-seed0"],
                    help="job ids; the first one's moved-box records give the episode seeds and the replay check")
    ap.add_argument("--trials", nargs="+", type=int, default=[0, 10, 6])
    ap.add_argument("--out", default="docs/results/generalisation_diagnosis")
    ap.add_argument("--probe-seed", type=int, default=200)
    ap.add_argument("--probe-poses", type=int, default=8)
    ap.add_argument("--probe-frames", type=int, default=30)
    ap.add_argument("--probe-max-steps", type=int, default=25)
    ap.add_argument("--video-trial", type=int, default=None, help="a trial of the first run to write a GIF of")
    ap.add_argument("--video-stride", type=int, default=40)
    ap.add_argument("--horizon", type=int, default=1000)
    ap.add_argument("--yaw-jobs", nargs="*", default=[f"guapo-seed{i}" for i in range(5)],
                    help="fixed-pose jobs whose recorded moved-box outcomes are tabulated against the yaw change")
    args = ap.parse_args()

    import torch

    torch.set_num_threads(1)
    from guapo_robosuite.environments.make import make_peg_in_hole
    from guapo_robosuite.experiments.evaluation import make_method
    from guapo_robosuite.experiments.videos import CONTROL_HZ, encode_gif

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study = Path(args.study)
    ref = json.loads((study / "jobs" / f"{args.runs[0]}.json").read_text())["result"]["moved"]["episodes"]
    ref = {e["trial"]: e for e in ref}
    (out / "yaw_table.json").write_text(json.dumps(yaw_table(study, args.yaw_jobs), indent=1))
    env = make_peg_in_hole(use_wrist_camera=True, horizon=args.horizon)
    probe = None
    overview: dict[str, Any] = {}
    try:
        for job in args.runs:
            method = make_method("guapo", env, None, str(study / "runs" / job / "run"), "moved")
            if probe is None:
                probe, probe_info = fit_probe(method.policy.encoder, args.probe_seed, args.probe_poses,
                                              args.probe_frames, args.probe_max_steps)
                (out / "probe.json").write_text(json.dumps(probe_info, indent=1))
                print("probe", json.dumps({k: probe_info[k] for k in ("ridge_alpha", "probe", "mean_baseline", "seconds")}))
            for trial in args.trials:
                rec = ref[trial]
                stride = args.video_stride if (job == args.runs[0] and trial == args.video_trial) else None
                t0 = time.perf_counter()
                series, wrist, frames = replay(env, method, int(rec["episode_seed"]), probe, stride)
                s = series["summary"]
                check = {"recorded_job": args.runs[0], "recorded": {k: rec.get(k) for k in ("success", "steps", "rl_steps", "final_tip_to_hole_m")},
                         "box_pose_matches": bool(np.allclose(s["box_pos_world"], rec["box_pos_world"], atol=1e-9)
                                                  and abs(s["box_yaw_rad"] - rec["box_yaw_rad"]) < 1e-9)}
                if job == args.runs[0]:
                    check["outcome_matches"] = bool(s["success"] == rec["success"] and s["steps"] == rec["steps"]
                                                    and s["rl_steps"] == rec.get("rl_steps")
                                                    and abs(s["final_tip_to_hole_m"] - rec["final_tip_to_hole_m"]) < 1e-6)
                series["replay_check"] = check
                series["stats"] = stats(series)
                name = f"{job}_t{trial}"
                (out / f"{name}.json").write_text(json.dumps(series, separators=(",", ":")))
                plot_path(out / f"{name}_path.png", series, f"{job} trial {trial} ({'success' if s['success'] else 'fail'})")
                contact_sheet(out / f"{name}_wrist.png", wrist, series)
                if frames:
                    (out / f"{name}.gif").write_bytes(encode_gif(frames, CONTROL_HZ / stride))
                overview[name] = {"summary": {k: s[k] for k in ("success", "steps", "rl_steps", "final_tip_to_hole_m",
                                                                "S_u_hat", "mu_hole_rel_mm")},
                                  "replay_check": check, "stats": series["stats"]}
                overview[name]["summary"]["S_u_hat"] = {k: v for k, v in s["S_u_hat"].items() if k != "corners_rel_mm"}
                print(name, round(time.perf_counter() - t0, 1), "s", json.dumps(overview[name]), flush=True)
                (out / "summary.json").write_text(json.dumps(overview, indent=1))
    finally:
        env.close_renderers()
        env.close()


if __name__ == "__main__":
    main()
