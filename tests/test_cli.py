"""Smoke runs of every CLI command on a tiny budget, and their usage errors (exit status 2)."""

from __future__ import annotations

import argparse
import configparser
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from guapo_robosuite.cli import build_parser, main
from guapo_robosuite.cli.flag_names import name_flags
from guapo_robosuite.cli.parsing import DefaultsHelpFormatter
from guapo_robosuite.config.flags import plain_text
from tests.conftest import Guapo
from tests.test_headless import GUAPO, NOISE, run_bare

REPO = Path(__file__).resolve().parents[1]
#: What robosuite logs when it is imported on a machine like this one (no private macros, no robosuite_models, no mink).
ROBOSUITE_IMPORT_WARNINGS = ("[robosuite WARNING]", "private macro file", "robosuite_models", "mink")


def test_evaluate_writes_the_documented_json(guapo: Guapo, tmp_path: Path) -> None:
    out = tmp_path / "eval.json"
    proc = guapo("evaluate", "--method", "mb-perfect", "--trials", "2", "--seed", "0", "--json", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert "Success rate" in proc.stdout
    result = json.loads(out.read_text())
    for key in ("method", "trials", "seed", "success_rate", "avg_steps_to_success", "entered_S_u", "entered_S_u_hat", "episodes"):
        assert key in result
    assert result["trials"] == 2 and len(result["episodes"]) == 2
    # the output exists now: refused without --force, with a one-line message and status 2
    again = guapo("evaluate", "--method", "mb-perfect", "--trials", "1", "--json", str(out))
    assert again.returncode == 2
    assert "exists" in again.stderr and "Traceback" not in again.stderr


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["evaluate", "--method", "mb-psychic"], "invalid choice"),
        (["evaluate", "--method", "mb-perfect", "--trials", "0"], "--trials must be an integer in [1, "),
        (["evaluate", "--method", "mb-perfect", "--seed", "-3"], "--seed must be an integer in [0, "),
        (["dev", "bench", "env", "--steps", "many"], "positive integer"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_usage_errors_exit_2_without_traceback(guapo: Guapo, args: list[str], fragment: str) -> None:
    proc = guapo(*args)
    assert proc.returncode == 2
    assert fragment in proc.stderr
    assert "Traceback" not in proc.stderr


def test_bench_env_runs_on_a_tiny_budget(tmp_path: Path) -> None:
    """The installed command in a user's environment (no GL variable). It exits quietly: stock Lift's robosuite EGL
    context, made after PegInHole's renderers, registers robosuite's exit hook last, so that hook terminates the
    shared display before the package closes the renderers its pool still holds."""
    out = tmp_path / "bench.json"
    proc = run_bare([str(GUAPO), "dev", "bench", "env", "--steps", "5", "--skip-stock-path", "--json", str(out)])
    assert proc.returncode == 0, proc.stderr
    assert not any(noise in proc.stderr for noise in NOISE), proc.stderr
    result = json.loads(out.read_text())
    assert result["peg_in_hole_steps_per_s"] > 0 and result["stock_lift_wrist_camera_steps_per_s"] > 0
    assert result["ratio_vs_stock_lift"] == pytest.approx(
        result["peg_in_hole_steps_per_s"] / result["stock_lift_wrist_camera_steps_per_s"]
    )
    assert result["fast_options"] == {"wrist_view_geoms": "task", "controller_dynamics": "control_step"}
    assert result["fast_options_ratio_vs_stock_lift"] == pytest.approx(
        result["peg_in_hole_fast_options_steps_per_s"] / result["stock_lift_wrist_camera_steps_per_s"]
    )
    assert "ratio, with the options" in proc.stdout and result["machine"]
    for key in ("peg_in_hole_part_ms_per_step", "peg_in_hole_fast_options_part_ms_per_step"):
        parts = result[key]  # the env's own clock over the timed steps: each part took time, less than the step
        assert set(parts) == {"render", "control", "physics"} and all(v > 0 for v in parts.values())
        assert sum(parts.values()) < 1e3 / result[key.replace("part_ms_per_step", "steps_per_s")]


def test_collect_train_vae_train_and_evaluate_a_learned_method(guapo: Guapo, tmp_path: Path) -> None:
    demos, vae, run, ev = tmp_path / "d.hdf5", tmp_path / "vae.pt", tmp_path / "run", tmp_path / "ev.json"
    proc = guapo("collect", "--episodes", "2", "--out", str(demos), "--horizon", "30")
    assert proc.returncode == 0, proc.stderr
    again = guapo("collect", "--episodes", "2", "--out", str(demos))
    assert again.returncode == 2 and "resume" in again.stderr and "Traceback" not in again.stderr
    proc = guapo("train-vae", "--dataset", str(demos), "--out", str(vae), "--epochs", "1", "--batch-size", "8",
                 "--max-frames", "50", "--seed", "3")
    assert proc.returncode == 0, proc.stderr
    assert vae.is_file() and (tmp_path / "vae_recon.png").is_file()
    from guapo_robosuite.vae.checkpoint import load_checkpoint

    trained_with = load_checkpoint(vae)[1]["config"]  # each flag overrides its field of the cpu preset
    assert {k: trained_with[k] for k in ("epochs", "batch_size", "max_frames", "seed")} == {
        "epochs": 1, "batch_size": 8, "max_frames": 50, "seed": 3}
    assert trained_with["latent_dim"] == 64  # a flag not given keeps the preset's value
    proc = guapo(
        "train", "--method", "guapo", "--vae", str(vae), "--detector", "simulated", "--iterations", "1",
        "--episodes-per-iteration", "1", "--horizon", "20", "--out", str(run),
    )
    assert proc.returncode == 0, proc.stderr
    assert (run / "progress.csv").is_file()
    refused = guapo("train", "--method", "guapo", "--vae", str(vae), "--out", str(run), "--horizon", "20")
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    proc = guapo("evaluate", "--method", "guapo", "--checkpoint", str(run), "--trials", "1", "--horizon", "40",
                 "--json", str(ev), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(ev.read_text())
    assert result["method"] == "guapo" and result["setting"] == "fixed" and len(result["episodes"]) == 1
    assert result["episodes"][0]["steps"] <= 40
    wrong = guapo("evaluate", "--method", "sac", "--checkpoint", str(run), "--trials", "1", "--no-progress")
    assert wrong.returncode == 2 and "Traceback" not in wrong.stderr
    missing = guapo("evaluate", "--method", "guapo", "--trials", "1", "--no-progress")
    assert missing.returncode == 2 and "pass --checkpoint" in missing.stderr
    other_arm = guapo("evaluate", "--method", "guapo", "--checkpoint", str(run), "--robot", "UR5e", "--trials", "1")
    assert other_arm.returncode == 2 and "Traceback" not in other_arm.stderr
    assert "trained with robots='Panda', but the env has robots='UR5e'" in other_arm.stderr
    gif = tmp_path / "guapo.gif"  # the method is the checkpoint's
    proc = guapo("video", "--checkpoint", str(run), "--horizon", "6", "--stride", "3", "--out", str(gif))
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {gif} (guapo; trial 0: time out after 6 steps)" in proc.stdout
    png = tmp_path / "fig4.png"
    proc = guapo("curves", str(run), "--out", str(png))
    assert proc.returncode == 0, proc.stderr
    assert "guapo (1 iterations)" in proc.stdout
    import imageio.v3 as iio

    assert iio.imread(png).shape == (400, 1000, 4)  # 10 x 4 in at 100 dpi, RGBA
    assert "drawn to" not in proc.stderr  # one run: nothing cut
    not_a_run = guapo("curves", str(tmp_path), "--out", str(tmp_path / "x.png"))
    assert not_a_run.returncode == 2 and "Traceback" not in not_a_run.stderr


def test_video_of_a_scripted_method_writes_a_playable_gif_with_the_overlay(guapo: Guapo, tmp_path: Path) -> None:
    import imageio.v3 as iio

    from guapo_robosuite.experiments.videos import PANEL_PX

    gif = tmp_path / "mb.gif"
    proc = guapo("video", "--method", "mb-perfect", "--horizon", "10", "--stride", "5", "--trials", "2", "--out", str(gif))
    assert proc.returncode == 0, proc.stderr
    frames = iio.imread(gif, index=None)
    assert frames.shape == (2 * 3, 240, 320 + PANEL_PX, 3)  # s_0, s_5, s_10 of each trial; camera + panel
    assert frames[:, :, 320:].std() > 1.0  # the panel: the wrist view and the labels
    again = guapo("video", "--method", "mb-perfect", "--out", str(gif))
    assert again.returncode == 2 and "exists" in again.stderr
    for args, fragment in ((["--method", "mb-perfect", "--out", str(tmp_path / "v.mp4")], "must be a .gif"),
                           (["--out", str(tmp_path / "v.gif")], "--checkpoint"),
                           (["--method", "mb-perfect", "--task", "tighter", "--out", str(tmp_path / "t.gif")],
                            "--task: invalid choice: 'tighter'")):
        refused = guapo("video", *args)
        assert refused.returncode == 2 and fragment in refused.stderr and "Traceback" not in refused.stderr


def test_train_perception_on_a_tiny_budget(guapo: Guapo, tmp_path: Path) -> None:
    out = tmp_path / "w.pt"
    proc = guapo("train-perception", "--out", str(out), "--images", "4", "--epochs", "1", "--val-images", "2",
                 "--val-trials", "1")
    assert proc.returncode == 0, proc.stderr
    assert out.is_file() and out.with_suffix(".json").is_file()
    # the summary line: a hole error where a validation trial gave a pose, else n/a (never "nan cm"); failures of trials
    assert re.search(r"validation hole error (mean \d+\.\d\d cm|n/a \(no validation trial gave a pose\)), "
                     r"coverage .*, failures \d/1$", proc.stdout.strip()), proc.stdout
    assert json.loads(out.with_suffix(".json").read_text())["command"] == (  # the command line as the user gave it
        f"guapo train-perception --out {out} --images 4 --epochs 1 --val-images 2 --val-trials 1")
    again = guapo("train-perception", "--out", str(out), "--images", "4")
    assert again.returncode == 2 and "exists" in again.stderr


def test_reproduce_runs_the_tiny_preset(guapo: Guapo, tiny_study_run: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    """The CLI's end-to-end study: the session's tiny study is ``guapo reproduce --preset tiny --seeds 1`` (conftest's
    ``tiny_study_run``: the console script's main, in the test process, the API's dict kept for test_study.py):
    exit 0, the summary naming the folder, seven rows."""
    out, run = tiny_study_run
    assert run["exit_status"] == 0, run["stdout"]
    assert run["stdout"].startswith(f"{out}: table.*") and "failed jobs" not in run["stdout"]
    rows = json.loads((out / "table.json").read_text())["rows"]
    assert [r["method"] for r in rows] == ["mb-perfect", "mb-dope", "mb-rand-perfect", "mb-rand-dope", "sac", "residual", "guapo"]
    bad = guapo("reproduce", "--preset", "huge", "--out", str(tmp_path / "study"))
    assert bad.returncode == 2 and "invalid choice" in bad.stderr


def test_reproduce_on_a_finished_study_resumes_every_job_and_changes_no_result(guapo: Guapo, tiny_study_copy: Path) -> None:
    out = tiny_study_copy
    records = {p.name: p.read_bytes() for p in (out / "jobs").iterdir()}
    table = (out / "table.json").read_bytes()
    again = guapo("reproduce", "--preset", "tiny", "--seeds", "1", "--out", str(out), "--no-progress")
    assert again.returncode == 0, again.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert {j["status"] for j in manifest["jobs"].values()} == {"resumed"} and manifest["driver_runs"][-1]["jobs_run"] == 0
    assert {p.name: p.read_bytes() for p in (out / "jobs").iterdir()} == records and (out / "table.json").read_bytes() == table


def test_explore_runs_on_a_tiny_budget_and_reports_its_settings(guapo: Guapo, tmp_path: Path) -> None:
    """The command passes its flags to ``explore`` and writes its result: the same figures as the library call with
    those settings; in 80 steps π_MB brings the tip into S_u and π_RL's random actions take over (0 < fraction < 1)."""
    from guapo_robosuite.benchmarks.exploration import ExplorationConfig, explore

    out = tmp_path / "explore.json"
    proc = guapo("dev", "explore", "--episodes", "2", "--horizon", "80", "--seed", "3", "--rl-action-scale", "0.4",
                 "--task", "loose", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["settings"]["rl_action_scale"] == 0.4 and result["settings"]["seed"] == 3
    library = explore(ExplorationConfig(episodes=2, horizon=80, seed=3, rl_action_scale=0.4, task="loose"))
    assert {k: v for k, v in result.items() if k != "wall_time_s"} == {
        k: v for k, v in json.loads(json.dumps(library)).items() if k != "wall_time_s"}
    assert len(result["steps_to_success"]) == result["successes"]
    assert 0.0 < result["rl_fraction"] < 1.0
    # 40 steps from >= 30 cm away: the attractor has not brought the tip down to the opening yet
    assert result["min_depth_below_opening_m"] < 0.0 and result["over_opening_steps"] == 0
    perceived = tmp_path / "perceived.json"  # Ŝ_u from the simulated detector at each reset, pink actions
    proc = guapo("dev", "explore", "--episodes", "1", "--horizon", "30", "--task", "tight", "--S-u-hat", "perceived",
                 "--noise", "pink", "--json", str(perceived))
    assert proc.returncode == 0, proc.stderr
    settings = json.loads(perceived.read_text())["settings"]
    assert (settings["S_u_hat"], settings["noise"], settings["rl_action_scale"]) == ("perceived", "pink", 0.3)
    # perception's Ŝ_u is centred on its estimate, centimetres off; the found one on the hole itself
    assert json.loads(perceived.read_text())["S_u_hat_offset_m"] > 0.005 and result["S_u_hat_offset_m"] == 0.0
    bad = guapo("dev", "explore", "--S-u-half-extents", "0.01", "-0.01", "0.04")
    assert bad.returncode == 2 and "--S-u-half-extents" in bad.stderr and "Traceback" not in bad.stderr
    assert "S_u_half_extents_m" not in bad.stderr


def test_aim_measures_where_the_scripted_attractor_still_inserts(guapo: Guapo, tmp_path: Path) -> None:
    """On ``loose`` (3 mm of play, a 2.5 mm chamfer) the attractor aimed at the hole inserts, and aimed 10 mm off it
    ends on the box top; the command writes the library's figures."""
    out = tmp_path / "aim.json"
    proc = guapo("dev", "aim", "--task", "loose", "--errors-mm", "0", "10", "--directions", "2", "--horizon", "300",
                 "--env", "contact_friction=0.4", "--env", "impedance.error_clip_m=0.007,0.007,0.008", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["play_per_side_mm"] == pytest.approx(3.0) and result["settings"]["errors_mm"] == [0.0, 10.0]
    assert result["settings"]["env_changes"] == {"contact_friction": 0.4,  # a nested field changes the tier's own
                                                 "impedance": {"error_clip_m": [0.007, 0.007, 0.008]}}
    assert result["task_name"] == "custom"
    hit, miss = result["rows"]
    assert hit["successes"] == 2 and hit["steps_to_success"] < 300 and hit["ends"] == {"inserted": 2, "wedged": 0,
                                                                                        "on_top": 0}
    assert hit["miss_tip_to_aim_mm"] is None and hit["miss_tip_to_axis_mm"] is None
    assert miss["successes"] == 0 and miss["steps_to_success"] is None and miss["ends"]["on_top"] == 2
    # the misses rest on the box top about 10 mm from the axis, nearer their aim than the aim is to the axis (the
    # OSC's coupled stiffness slides the tip a few mm sideways as it presses down)
    assert miss["miss_tip_to_aim_mm"] < 10.0 and 7.0 < miss["miss_tip_to_axis_mm"] < 13.0
    assert "aim error (mm)" in proc.stdout and "with {'contact_friction': 0.4" in proc.stdout
    bad = guapo("dev", "aim", "--errors-mm", "1", "-1")
    assert bad.returncode == 2 and "--errors-mm" in bad.stderr and "Traceback" not in bad.stderr
    own = guapo("dev", "aim", "--env", "horizon=5")
    assert own.returncode == 2 and "may not set 'horizon'" in own.stderr and "Traceback" not in own.stderr


#: The commands none of whose flags stands for a config field, and why.
NO_CONFIG_COMMANDS: dict[str, str] = {
    "evaluate-perception": "its flags are evaluate_perception()'s arguments",
    "curves": "its flags are plot_runs()'s arguments",
    "video": "its flags are write_video()'s arguments",
    "reproduce": "its flags are reproduce()'s arguments; --vae-source overrides the chosen preset's field (default "
                 "None: the preset's own, as --preset picks one of several StudyPresets)",
    "train-vae": "--epochs/--beta/--latent/--batch-size/--max-frames/--seed override a VAETrainingConfig preset "
                 "(default None: the --preset's value, "
                 "which --help shows); the preset, not one default, holds them",
    "dev bench env": "its flags are bench_env()'s arguments",
    "dev bench train": "its flags are bench_train()'s arguments",
    "dev calibrate": "its flags are run_calibration()'s arguments; the candidates file holds the task fields",
    "dev fuzz": "its flags are the artefacts and fuzz()'s trial counts, seed and timeout",
}

#: The options of the commands with config flags that stand for no config field, and why.
NOT_CONFIG_FLAGS: dict[str, dict[str, str]] = {
    "collect": {
        "--episodes": "collect()'s target number of demos (required)",
        "--out": "the output file (required)",
        "--resume": "collect()'s resume argument, off unless given",
        "--seed": "collect()'s seed argument: None is 0 for a new file, the file's own on --resume",
        "--no-progress": "hides the progress bar, off unless given",
        "--task": "the env's task keyword (None: PegInHoleConfig's defaults, the loose tier)",
    },
    "evaluate": {
        "--method": "evaluate()'s method (required)",
        "--horizon": "the env's horizon keyword; its default is PegInHoleConfig.horizon itself",
        "--json": "the output file; None: print only",
        "--force": "overwrite, off unless given",
        "--detector": "evaluate()'s detector argument; None: a learned method's own, simulated for the scripted ones",
        "--checkpoint": "evaluate()'s checkpoint argument (a learned method's run folder); None for the scripted ones",
        "--robot": "the env's robots keyword; its default is environments.make.DEFAULT_ROBOT itself",
        "--task": "the env's task keyword (None: a checkpoint's own task, else the default tier)",
        "--no-progress": "hides the progress bar, off unless given",
    },
    "train": {
        "--method": "sets TrainConfig.method, but required: no default to compare",
        "--vae": "sets TrainConfig.vae_path; None stands for its '' (the encoder shipped with the package)",
        "--out": "the run folder (required)",
        "--resume": "train()'s resume argument, off unless given",
        "--no-progress": "hides the progress bar, off unless given",
        "--env": "sets TrainConfig.env_changes (a mapping: FIELD=VALUE items); None stands for its {} (the tier as it is)",
    },
    "train-perception": {
        "--out": "the weights file (required)",
        "--force": "overwrite, off unless given",
        "--resume": "train_perception()'s resume argument, off unless given",
        "--no-progress": "hides the progress bar, off unless given",
    },
    "probe-latent": {
        "--vae": "probe_latent()'s checkpoint argument (None: the shipped encoder)",
        "--camera": "picks ProbeConfig.env_kwargs: stock is {} (its default), tilted PegInHoleConfig.TILTED_WRIST_CAMERA",
        "--task": "adds the env's task keyword to ProbeConfig.env_kwargs (None: none, the loose tier)",
        "--json": "the output file (None: print only)",
        "--force": "overwrite --json, off unless given",
    },
    "dev explore": {
        "--json": "the output file (None: print only)",
        "--force": "overwrite --json, off unless given",
    },
    "dev aim": {
        "--env": "sets AimConfig.env_changes (a mapping: FIELD=VALUE items); None stands for its {} (the tier as it is)",
        "--json": "the output file (None: print only)",
        "--force": "overwrite --json, off unless given",
    },
}

#: The least each config command needs to parse, and the fields it sets itself (from_args' ``fixed``).
MINIMAL_ARGS: dict[str, tuple[list[str], dict[str, object]]] = {
    "collect": (["--episodes", "1", "--out", "o.hdf5"], {}),
    "evaluate": (["--method", "mb-perfect"], {}),
    "train": (["--method", "guapo", "--out", "o"], {"method": "guapo"}),
    "train-perception": (["--out", "w.pt"], {}),
    "probe-latent": ([], {}),
    "dev explore": ([], {}),
    "dev aim": ([], {}),
}


def _config_parsers() -> dict[str, argparse.ArgumentParser]:
    """Every runnable subcommand's parser, its config flags added."""
    from guapo_robosuite.cli.parsing import ensure_populated

    return {command: ensure_populated(parser) for command, parser in _leaf_parsers(build_parser()).items()}


def test_every_config_flag_defaults_to_its_config_field() -> None:
    """Every subcommand (nested ones too) is walked. A flag added from a config's declaration defaults to the
    field's declared default; a flag that leaves the default to a config (``default_from``) defaults to None and
    names a field that exists; every other flag of such a command is listed in NOT_CONFIG_FLAGS with a reason,
    and a command without config flags in NO_CONFIG_COMMANDS. Parsing no config flag builds the declared defaults."""
    import importlib

    from guapo_robosuite.cli.parsing import CONFIG_DEFAULT
    from guapo_robosuite.config import CONFIG_FIELD, default_at, from_args

    parsers = _config_parsers()
    assert set(parsers) == set(NO_CONFIG_COMMANDS) | set(NOT_CONFIG_FLAGS), "list each command in one of the tables"
    assert "dev explore" in NOT_CONFIG_FLAGS and "dev bench train" in NO_CONFIG_COMMANDS  # (nested subcommands)
    for command, parser in parsers.items():
        options = [a for a in parser._actions if a.option_strings and a.dest != "help"]
        from_config = [a for a in options if hasattr(a, CONFIG_FIELD) or hasattr(a, CONFIG_DEFAULT)]
        if command in NO_CONFIG_COMMANDS:
            assert not from_config, f"guapo {command} has config flags now: move it to NOT_CONFIG_FLAGS"
            continue
        assert from_config, command
        listed = NOT_CONFIG_FLAGS[command]
        assert set(listed) <= {a.option_strings[0] for a in options}, f"guapo {command}: stale NOT_CONFIG_FLAGS"
        fields: dict[type, list[str]] = {}
        for action in options:
            flag = action.option_strings[0]
            if hasattr(action, CONFIG_FIELD):
                cls, path = getattr(action, CONFIG_FIELD)
                assert action.default == default_at(cls, path), (command, flag, action.default, default_at(cls, path))
                assert flag not in listed, (command, flag)
                fields.setdefault(cls, []).append(".".join(path))
            elif hasattr(action, CONFIG_DEFAULT):
                module, name, dotted = getattr(action, CONFIG_DEFAULT)
                default_at(getattr(importlib.import_module(module), name), dotted.split("."))  # the field exists
                assert action.default is None, (command, flag, action.default)  # the config applies its own
                assert flag not in listed, (command, flag)
            else:
                assert flag in listed, (f"guapo {command} {flag} stands for no config field: declare it in the "
                                        f"config (add_arguments), or list it in NOT_CONFIG_FLAGS with a reason")
        argv, fixed = MINIMAL_ARGS[command]
        args = parser.parse_args(argv)
        for cls, paths in fields.items():
            assert from_args(args, cls, paths, **fixed) == cls(**fixed), (command, cls.__name__)
    from guapo_robosuite.cli.learn import TRAIN_FLAGS
    from guapo_robosuite.training import TrainConfig

    old = build_parser().parse_args(["train", "--method", "guapo", "--out", "o", "--attractor-funnel-slope", "0.7"])
    assert from_args(old, TrainConfig, TRAIN_FLAGS, method="guapo").attractor.funnel_slope == 0.7  # the old name


# ------------------------------------------------------------------------------------------------
# robosuite's import-time warnings, flag names in error messages, defaults in --help, the detector default
# ------------------------------------------------------------------------------------------------
def test_the_console_script_prints_no_robosuite_warnings() -> None:
    setup = configparser.ConfigParser()
    setup.read(REPO / "setup.cfg")
    assert setup["options.entry_points"]["console_scripts"].split() == ["guapo", "=", "guapo_robosuite_cli:main"]
    installed = Path(sys.executable).parent / "guapo"  # the script pip wrote from that entry point
    assert "guapo_robosuite_cli" in installed.read_text(), f"{installed} is stale: rerun `make install`"
    commands = [[str(installed), "--help"], [str(installed), "evaluate", "--help"],
                [sys.executable, "-m", "guapo_robosuite_cli", "train", "--help"]]
    for command in commands:
        proc = subprocess.run(command, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert "usage: guapo" in proc.stdout
        assert proc.stderr == "", (command, proc.stderr)
        for fragment in ROBOSUITE_IMPORT_WARNINGS:
            assert fragment not in proc.stdout, (command, fragment)


def test_help_loads_no_training_library() -> None:
    """``guapo --help`` and a command's help build every flag from the configs' declarations without importing
    torch, SB3, matplotlib or scipy.stats (guapo_robosuite.lazy): the package's re-exports load on first use."""
    code = ("import sys, contextlib, io, guapo_robosuite_cli as c\n"
            "for argv in (['--help'], ['train', '--help'], ['reproduce', '--help'], ['evaluate', '--help']):\n"
            "    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
            "        c.main(argv)\n"
            "print(sorted(m for m in ('torch', 'stable_baselines3', 'matplotlib', 'scipy.stats') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]", proc.stdout


def test_the_launcher_silences_only_the_import() -> None:
    """After the quiet import, robosuite's logger works again: only the import is silenced."""
    code = ("import logging, guapo_robosuite_cli as c; c.import_quietly(); "
            "from guapo_robosuite.verbosity import ROBOSUITE_LOGGER; "
            "logging.getLogger(ROBOSUITE_LOGGER).warning('after the import')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "after the import" in proc.stderr
    assert not any(fragment in proc.stderr for fragment in ROBOSUITE_IMPORT_WARNINGS[1:])


@pytest.mark.parametrize(
    "message, flags, expected",
    [
        ("method 'guapo' is trained: pass checkpoint (the `guapo train` output folder)", {"checkpoint": "--checkpoint"},
         "method 'guapo' is trained: pass --checkpoint (the `guapo train` output folder)"),
        ("'/data/vae_path/v.pt': vae_path is not a file", {"vae_path": "--vae"}, "'/data/vae_path/v.pt': --vae is not a file"),
        ("'/r/iter_1' was trained with box_placement='random': only setting='moved' applies", {"setting": "--setting"},
         "'/r/iter_1' was trained with box_placement='random': only --setting moved applies"),
        ("'/r/meta.json': is a checkpoint of method 'guapo', not 'sac'", {"checkpoint": "--checkpoint", "method": "--method"},
         "'/r/meta.json': is a checkpoint of method 'guapo', not 'sac'"),
        ("cannot resume 'm.json' with a different config (detector: checkpoint 'learned' vs now 'simulated')",
         {"detector": "--detector"}, "cannot resume 'm.json' with a different config (--detector: checkpoint 'learned' vs now 'simulated')"),
        ("seed must be at most 2**32 - 1, got 5000000000", {"seed": "--seed"}, "--seed must be at most 2**32 - 1, got 5000000000"),
        ("output folder 'o' is not empty; pass --resume to continue", {"resume": "--resume"},
         "output folder 'o' is not empty; pass --resume to continue"),
    ],
)
def test_name_flags_rewrites_only_the_names_of_values(message: str, flags: dict[str, str], expected: str) -> None:
    assert name_flags(message, flags) == expected


@pytest.mark.parametrize(
    "argv, flag, internal",
    [
        (["evaluate", "--method", "guapo", "--trials", "1", "--no-progress"], "pass --checkpoint", "pass checkpoint"),
        (["evaluate", "--method", "mb-perfect", "--checkpoint", "run", "--no-progress"], "--checkpoint", "no checkpoint"),
        (["train", "--method", "sac", "--vae", "no-such-vae.pt", "--out", "{tmp}/run"], "--vae", "vae_path"),
        (["train", "--method", "sac", "--vae", "v.pt", "--covariance-scale", "-1", "--out", "{tmp}/run"],
         "--covariance-scale must", "perception_covariance_scale"),
    ],
)
def test_library_errors_name_the_flag_the_user_typed(
    argv: list[str], flag: str, internal: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err
    assert flag in err and internal not in err, err
    assert err.startswith(f"guapo {argv[0]}: error: ") and "Traceback" not in err


def _leaf_parsers(parser: argparse.ArgumentParser, prefix: str = "") -> dict[str, argparse.ArgumentParser]:
    out: dict[str, argparse.ArgumentParser] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.update(_leaf_parsers(sub, f"{prefix}{name} ") or {f"{prefix}{name}": sub})
    return out


def test_every_option_shows_its_default_in_help() -> None:
    parsers = _leaf_parsers(build_parser())
    assert {"evaluate", "evaluate-perception", "train", "reproduce", "dev bench env", "dev bench train", "dev explore"} <= set(parsers)
    for command, parser in parsers.items():
        formatter = parser._get_formatter()
        assert isinstance(formatter, DefaultsHelpFormatter), command
        for action in parser._actions:
            if not action.option_strings or action.required or action.default is argparse.SUPPRESS:
                continue
            if action.nargs == 0 and isinstance(action.default, bool):  # a flag, off unless given
                continue
            text = formatter._get_help_string(action) or ""
            assert "default" in text, f"guapo {command} {action.option_strings[0]}: {text!r}"


def test_help_shows_docstrings_without_their_markup() -> None:
    """A flag's help comes from its field's docstring; the reST roles and literals there read plainly in a terminal."""
    for command, parser in _leaf_parsers(build_parser()).items():
        for action in parser._actions:
            text = action.help or ""
            assert "``" not in text and not re.search(r":[a-z]+:`", text), f"guapo {command} {action.option_strings}: {text!r}"
    assert plain_text("tier (:mod:`guapo_robosuite.environments.tasks`), :class:`~a.b.TrainConfig`, ``seed``") == (
        "tier (guapo_robosuite.environments.tasks), TrainConfig, seed")


def test_help_shows_the_config_defaults_the_options_leave_to_the_config(monkeypatch: pytest.MonkeyPatch) -> None:
    from guapo_robosuite.training import TrainConfig

    monkeypatch.setenv("COLUMNS", "300")
    parsers = _leaf_parsers(build_parser())
    train_help = " ".join(parsers["train"].format_help().split())
    config = TrainConfig(vae_path="v.pt")
    assert f"(§IV-D: 60) (default: {config.iterations})" in train_help
    assert f"(default: {config.detector})" in train_help and f"(default: {config.sac.exploration_noise})" in train_help
    evaluate_help = " ".join(parsers["evaluate"].format_help().split())
    assert "number of trials (default: 30)" in evaluate_help
    assert "checkpoint was trained with; simulated for the scripted methods" in evaluate_help


def test_reproduce_help_names_what_each_variant_changes(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each ``--variant`` name is shown with its own row label, from the variant table, not one shared description."""
    from guapo_robosuite.experiments.rows import VARIANTS

    monkeypatch.setenv("COLUMNS", "300")
    text = " ".join(_leaf_parsers(build_parser())["reproduce"].format_help().split())
    for name, variant in VARIANTS.items():
        assert f"{name}: {variant.display_name}" in text, name


def test_evaluate_uses_the_detector_the_checkpoint_was_trained_with(
    vae_file: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    # a detector other than the default (simulated), stored in the checkpoint's meta.json
    assert main(["train", "--method", "sac", "--vae", vae_file, "--iterations", "1", "--episodes-per-iteration", "1",
                 "--horizon", "10", "--detector", "learned", "--out", str(run)]) == 0
    from guapo_robosuite.sac.checkpoint import read_meta, resolve_checkpoint

    assert read_meta(resolve_checkpoint(run))["config"]["detector"] == "learned"
    evaluate = ["evaluate", "--method", "sac", "--checkpoint", str(run), "--setting", "moved", "--trials", "1",
                "--horizon", "5", "--no-progress", "--json"]
    assert main([*evaluate, str(tmp_path / "own.json")]) == 0  # perception runs every trial in the moved setting
    own = json.loads((tmp_path / "own.json").read_text())
    assert own["detector"] == "learned" and own["episodes"][0]["perception"]
    assert main([*evaluate, str(tmp_path / "override.json"), "--detector", "simulated"]) == 0
    assert json.loads((tmp_path / "override.json").read_text())["detector"] == "simulated"
    assert "detector: simulated" in capsys.readouterr().out
    # the scripted methods keep the simulated detector as their default
    assert main(["evaluate", "--method", "mb-dope", "--trials", "1", "--horizon", "5", "--no-progress",
                 "--json", str(tmp_path / "scripted.json")]) == 0
    assert json.loads((tmp_path / "scripted.json").read_text())["detector"] == "simulated"


def test_every_command_and_config_defaults_to_the_simulated_detector() -> None:
    """One default: each command's --detector (through its config where a config holds it), TrainConfig's, the study's
    and the scripted methods' (evaluate's and video's None stands for the checkpoint's detector, else simulated)."""
    import inspect

    from guapo_robosuite.cli.parsing import CONFIG_DEFAULT
    from guapo_robosuite.config import CONFIG_FIELD, default_at
    from guapo_robosuite.experiments.evaluation import DEFAULT_SCRIPTED_DETECTOR
    from guapo_robosuite.experiments.perception_evaluation import evaluate_perception
    from guapo_robosuite.experiments.study import reproduce
    from guapo_robosuite.training import TrainConfig

    seen = {}
    for command, parser in _config_parsers().items():
        for action in parser._actions:
            if "--detector" in action.option_strings:
                if hasattr(action, CONFIG_FIELD):
                    cls, path = getattr(action, CONFIG_FIELD)
                    seen[command] = default_at(cls, path)
                else:
                    assert not hasattr(action, CONFIG_DEFAULT), command
                    seen[command] = action.default
    assert {"train", "evaluate", "evaluate-perception", "reproduce"} <= set(seen)
    assert seen.pop("evaluate") is None and seen.pop("video") is None  # a run's own detector, else simulated
    assert set(seen.values()) == {"simulated"}, seen
    assert TrainConfig().detector == DEFAULT_SCRIPTED_DETECTOR == "simulated"
    for fn in (reproduce, evaluate_perception):
        parameter = inspect.signature(fn).parameters["detector"]
        assert parameter.default in ("simulated", inspect.Parameter.empty), fn


def test_version_prints_the_package_version(guapo: Guapo) -> None:
    import guapo_robosuite

    proc = guapo("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"guapo {guapo_robosuite.__version__}"


def test_every_long_command_has_no_progress() -> None:
    parsers = _config_parsers()
    for command in ("evaluate", "evaluate-perception", "collect", "train-vae", "train", "train-perception", "reproduce"):
        (action,) = [a for a in parsers[command]._actions if "--no-progress" in a.option_strings]
        assert action.default is False and "terminal" in action.help, command
