"""Demo files: robomimic layout, crash safety, resume, reader errors, playback (guapo_robosuite.demos)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import robosuite

import guapo_robosuite  # noqa: F401
from guapo_robosuite.demos import IMAGE_KEY, OBS_KEYS, Demo, DemoFile, DemoWriter, restore_state
from guapo_robosuite.demos.collection import collect
from guapo_robosuite.environments import make_peg_in_hole
from guapo_robosuite.errors import ConfigError, DataFileError, OutputExistsError

HORIZON = 40
ENV_KWARGS = {"horizon": HORIZON}
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def collected(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """A tiny collection of 2 short episodes, shared by the module."""
    out = tmp_path_factory.mktemp("demos") / "demos.hdf5"
    summary = collect(2, out, seed=3, progress=False, env_kwargs=ENV_KWARGS)
    return out, summary


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


def _fake_demo(n: int = 3) -> Demo:
    obs = {
        IMAGE_KEY: np.zeros((n, 64, 64, 3), np.uint8),
        "robot0_joint_pos": np.zeros((n, 7)),
        "robot0_joint_vel": np.zeros((n, 7)),
        "robot0_eef_pos": np.zeros((n, 3)),
    }
    return Demo(
        obs=obs,
        next_obs={k: v.copy() for k, v in obs.items()},
        actions=np.zeros((n, 3)),
        rewards=-np.ones(n),
        dones=np.zeros(n, np.int64),
        states=np.zeros((n, 15)),
        model_file="<mujoco/>",
    )


ENV_ARGS = {"env_name": "PegInHole", "type": 1, "env_version": "1.5.2", "env_kwargs": {"robots": "Panda"}}


# ------------------------------------------------------------------------------------------------
def test_layout_follows_robomimic(collected: tuple[Path, dict]) -> None:
    path, summary = collected
    assert summary["collected"] == 2 and summary["total_demos"] == 2 and summary["frames_per_s"] > 0
    with h5py.File(path, "r") as f:
        data = f["data"]
        names = sorted(data, key=lambda k: int(k[5:]))
        assert names == ["demo_0", "demo_1"]
        env_args = json.loads(data.attrs["env_args"])
        assert env_args["env_name"] == "PegInHole" and env_args["type"] == 1
        kw = env_args["env_kwargs"]
        assert kw["robots"] == "Panda" and kw["horizon"] == HORIZON and "hole_width_m" in kw and "S_u_half_extents_m" in kw
        total = 0
        for name in names:
            g = data[name]
            n = int(g.attrs["num_samples"])
            total += n
            assert 1 <= n <= HORIZON
            assert g.attrs["model_file"].startswith("<mujoco")
            assert g["actions"].shape == (n, 3) and np.all(np.abs(g["actions"][()]) <= 1)
            assert g["rewards"].shape == (n,) and g["dones"].shape == (n,)
            assert g["dones"][-1] == 1 and not g["dones"][:-1].any()
            assert g["states"].ndim == 2 and g["states"].shape[0] == n
            for grp in ("obs", "next_obs"):
                for key in OBS_KEYS:
                    assert g[grp][key].shape[0] == n
                    assert g[grp][key].compression == "gzip" and g[grp][key].chunks is not None
                assert g[grp][IMAGE_KEY].dtype == np.uint8 and g[grp][IMAGE_KEY].shape == (n, 64, 64, 3)
                assert g[grp]["robot0_joint_pos"].shape == (n, 7) and g[grp]["robot0_joint_vel"].shape == (n, 7)
                assert g[grp]["robot0_eef_pos"].shape == (n, 3)
            # next_obs[t] is obs[t + 1]
            np.testing.assert_array_equal(g["next_obs/robot0_joint_pos"][:-1], g["obs/robot0_joint_pos"][1:])
        assert int(data.attrs["total"]) == total
        train = [x.decode() for x in f["mask/train"][()]]
        valid = [x.decode() for x in f["mask/valid"][()]]
        assert f["mask/train"].dtype.kind == "S"
        assert sorted(train + valid) == names and not set(train) & set(valid)
        assert valid == ["demo_1"]
    with DemoFile(path) as df:
        assert df.demo_names == ("demo_0", "demo_1") and df.info.total == total
        df.verify_data()


def test_refuses_existing_file_without_resume(collected: tuple[Path, dict], tmp_path: Path) -> None:
    path = _copy(collected[0], tmp_path / "d.hdf5")
    with pytest.raises(OutputExistsError, match="--resume"):
        collect(3, path, progress=False, env_kwargs=ENV_KWARGS)
    with pytest.raises(OutputExistsError):
        DemoWriter(path, ENV_ARGS)


def test_resume_appends_and_matches_uninterrupted(collected: tuple[Path, dict], tmp_path: Path) -> None:
    path = _copy(collected[0], tmp_path / "d.hdf5")
    with DemoFile(path) as df:
        first = df.read("demo_0", "actions")
    # target total 3: appends one demo; the seed comes from the file
    summary = collect(3, path, resume=True, progress=False, env_kwargs=ENV_KWARGS)
    assert summary["existing_demos"] == 2 and summary["collected"] == 1 and summary["total_demos"] == 3
    with DemoFile(path) as df:
        assert df.demo_names == ("demo_0", "demo_1", "demo_2")
        assert df.info.total == sum(df.info.num_samples.values())
        np.testing.assert_array_equal(df.read("demo_0", "actions"), first)
        assert df.demo_attrs("demo_2")["episode_seed"] != df.demo_attrs("demo_1")["episode_seed"]
    with pytest.raises(ConfigError, match="seed"):
        collect(4, path, seed=99, resume=True, progress=False, env_kwargs=ENV_KWARGS)
    with pytest.raises(ConfigError, match="env_args"):
        collect(4, path, resume=True, progress=False, env_kwargs={"horizon": HORIZON + 1})


def test_playback_reproduces_observation(collected: tuple[Path, dict]) -> None:
    with DemoFile(collected[0]) as df:
        demo = df.load_demo("demo_0")
    env = make_peg_in_hole(seed=123, horizon=HORIZON)
    try:
        env.reset()
        t = demo.num_samples // 2
        obs = restore_state(env, demo.states[0], model_file=demo.model_file, demo_attrs=demo.attrs)
        np.testing.assert_allclose(obs["robot0_joint_pos"], demo.obs["robot0_joint_pos"][0], atol=1e-9)
        np.testing.assert_allclose(obs["robot0_eef_pos"], demo.obs["robot0_eef_pos"][0], atol=1e-9)
        obs = restore_state(env, demo.states[t])
        np.testing.assert_allclose(obs["robot0_joint_pos"], demo.obs["robot0_joint_pos"][t], atol=1e-9)
        np.testing.assert_allclose(obs["robot0_joint_vel"], demo.obs["robot0_joint_vel"][t], atol=1e-9)
        diff = np.abs(obs[IMAGE_KEY].astype(int) - demo.obs[IMAGE_KEY][t].astype(int))
        assert diff.mean() < 1.0
    finally:
        env.close_renderers()
        env.close()


def test_robomimic_reset_to_sequence_reproduces_the_demo(collected: tuple[Path, dict]) -> None:
    """The env robomimic's ``EnvRobosuite`` builds from ``env_args``, reset the way its ``reset_to`` does.

    robomimic (``envs/env_robosuite.py``) calls ``robosuite.make(env_name, **env_kwargs)`` with its own
    flags on top, and ``reset_to({"model": model_file, "states": states[0]})`` runs ``reset()``,
    ``reset_from_xml_string(edit_model_xml(model))``, ``sim.reset()``, ``set_state_from_flattened``
    and ``forward()``. No demo attribute is used: the box must come back from the XML alone.
    """
    with DemoFile(collected[0]) as df:
        env_args = df.info.env_args
        demo = df.load_demo("demo_1")
    kwargs = dict(env_args["env_kwargs"])
    kwargs.update(has_renderer=False, has_offscreen_renderer=True, ignore_done=True, use_object_obs=True,
                  use_camera_obs=True, camera_depths=False)  # robomimic's update_kwargs with use_image_obs=True
    env = robosuite.make(env_args["env_name"], seed=999, **kwargs)  # another seed: reset() alone puts the box elsewhere
    try:
        env.reset()
        assert np.linalg.norm(env.box_pos_world - np.asarray(demo.attrs["box_pos_world"])) > 1e-3
        env.reset_from_xml_string(env.edit_model_xml(demo.model_file))
        env.sim.reset()
        for t in (0, demo.num_samples - 1):
            env.sim.set_state_from_flattened(demo.states[t])
            env.sim.forward()
            obs = env._get_observations(force_update=True)
            np.testing.assert_allclose(env.box_pos_world, demo.attrs["box_pos_world"], atol=1e-5)  # XML keeps 6 digits
            assert abs(env.box_yaw_rad - float(demo.attrs["box_yaw_rad"])) < 1e-5
            np.testing.assert_allclose(obs["robot0_joint_pos"], demo.obs["robot0_joint_pos"][t], atol=1e-9)
            np.testing.assert_allclose(obs["object-state"], env.peg_tip_pos_world)
            diff = np.abs(obs[IMAGE_KEY].astype(int) - demo.obs[IMAGE_KEY][t].astype(int))
            assert diff.mean() < 1.0  # the wrist view shows the box where the demo had it
    finally:
        env.close_renderers()
        env.close()


# ------------------------------------------------------------------------------------------------
def test_reader_errors_name_file_and_problem(collected: tuple[Path, dict], tmp_path: Path) -> None:
    missing = tmp_path / "missing.hdf5"
    with pytest.raises(DataFileError, match="missing.hdf5.*no such file"):
        DemoFile(missing)
    empty = tmp_path / "empty.hdf5"
    empty.write_bytes(b"")
    with pytest.raises(DataFileError, match="empty.hdf5.*not a readable HDF5"):
        DemoFile(empty)
    src = collected[0].read_bytes()
    truncated = tmp_path / "truncated.hdf5"
    truncated.write_bytes(src[: len(src) // 3])
    with pytest.raises(DataFileError, match="truncated.hdf5"):
        with DemoFile(truncated) as df:
            df.verify_data()
    garbage = tmp_path / "garbage.hdf5"
    garbage.write_bytes(os.urandom(4096))
    with pytest.raises(DataFileError, match="garbage.hdf5"):
        DemoFile(garbage)
    # corrupt bytes in the middle (data chunks): caught at read time
    corrupt = tmp_path / "corrupt.hdf5"
    buf = bytearray(src)
    mid = len(buf) // 2
    buf[mid : mid + 20000] = os.urandom(20000)
    corrupt.write_bytes(bytes(buf))
    with pytest.raises(DataFileError, match="corrupt.hdf5"):
        with DemoFile(corrupt) as df:
            df.verify_data()


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda f: f.__delitem__("data"), "no 'data' group"),
        (lambda f: f["data"].attrs.__delitem__("env_args"), "env_args"),
        (lambda f: f["data"].attrs.__setitem__("env_args", "{not json"), "not valid JSON"),
        (lambda f: f["data"].attrs.__setitem__("total", 1), "total"),
        (lambda f: f["data/demo_0"].__delitem__("actions"), "demo_0/actions is missing"),
        (lambda f: f["data/demo_0/obs"].__delitem__("robot0_joint_vel"), "lacks"),
        (lambda f: f["data/demo_0"].attrs.__delitem__("model_file"), "model_file"),
        (lambda f: f["data/demo_0"].attrs.__delitem__("num_samples"), "incomplete"),
        (lambda f: f.__delitem__("mask"), "mask"),
        (lambda f: f["data"].create_group("stuff"), "unexpected entry"),
        (lambda f: f["data/demo_0/obs"].__delitem__(IMAGE_KEY) or f["data/demo_0/obs"].create_dataset(IMAGE_KEY, data=np.zeros((f["data/demo_0"].attrs["num_samples"], 64, 64, 3), np.float32)), "uint8"),
    ],
)
def test_reader_rejects_wrong_layout(collected: tuple[Path, dict], tmp_path: Path, edit, message: str) -> None:
    path = _copy(collected[0], tmp_path / "bad.hdf5")
    with h5py.File(path, "a") as f:
        edit(f)
    with pytest.raises(DataFileError, match=message) as info:
        DemoFile(path)
    assert "bad.hdf5" in str(info.value)


def test_resume_drops_incomplete_demo(tmp_path: Path) -> None:
    path = tmp_path / "w.hdf5"
    w = DemoWriter(path, ENV_ARGS)
    w.append(_fake_demo(3))
    w.append(_fake_demo(4))
    w.close()
    with h5py.File(path, "a") as f:  # a file written before the journal, killed inside the write of demo_1
        del f["data/demo_1"].attrs["num_samples"]
    with pytest.raises(DataFileError, match="demo_1 is incomplete"):
        DemoFile(path)
    w2 = DemoWriter(path, ENV_ARGS, resume=True)
    assert w2.dropped_incomplete == ["demo_1"] and w2.num_demos == 1 and w2.total == 3
    assert w2.append(_fake_demo(2)) == "demo_1"
    with DemoFile(path) as df:
        assert df.demo_names == ("demo_0", "demo_1") and df.info.total == 5
    w2.close()
    with pytest.raises(ConfigError, match="env_args"):
        DemoWriter(path, {**ENV_ARGS, "env_name": "Other"}, resume=True)
    with pytest.raises(ConfigError):
        w2.append(Demo(**{**_fake_demo(2).__dict__, "rewards": np.zeros(5)}))


def test_sigkill_mid_run_leaves_valid_file(tmp_path: Path) -> None:
    out = tmp_path / "killed.hdf5"
    script = textwrap.dedent(
        f"""
        import sys
        from guapo_robosuite.demos.collection import collect
        def on_demo(name, record):
            print("DONE", name, flush=True)
        collect(50, {str(out)!r}, seed=0, progress=False, env_kwargs={{"horizon": {HORIZON}}}, on_demo=on_demo)
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
    )
    try:
        assert proc.stdout is not None
        done = []
        deadline = time.monotonic() + 60
        while len(done) < 2 and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            if line.startswith("DONE"):
                done.append(line.split()[1])
        assert len(done) == 2, "the collection did not finish two demos"
        time.sleep(0.1)  # into the next episode
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    with DemoFile(out) as df:
        assert set(done) <= set(df.demo_names)
        assert df.info.total == sum(df.info.num_samples.values())
        df.verify_data()
    # the killed run can be completed with --resume
    w = DemoWriter(out, DemoFile.inspect(out).env_args, resume=True)
    assert w.num_demos >= 2 and not w.dropped_incomplete
