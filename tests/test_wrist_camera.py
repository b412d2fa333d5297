"""The wrist camera mount: at the poses where π_RL acts it sees the peg tip and the hole opening together.

Visibility is measured on real renders: the opening's interior (a grid on the hole's top plane, box frame) is
projected through the camera model, and MuJoCo's segmentation render of the wrist view (same scene options as
the lean wrist render, same 64×64 size) says what each of those pixels shows. A ray from the camera through a
point inside the opening first meets either the peg (occluded) or, past the opening plane, a box geom inside the
hole (visible): nothing else lies between.
"""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
import torch

from guapo_robosuite.cli import main
from guapo_robosuite.controllers.attractor import Attractor
from guapo_robosuite.environments import make_peg_in_hole
from guapo_robosuite.environments.cameras import WRIST_CAMERA
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import ConfigError
from guapo_robosuite.io.atomic import atomic_write_json

torch.set_num_threads(1)

#: Hand-over poses: tip 1–2 cm above the opening, 1 cm off its axis towards (+) and away from (−) the camera
#: and to either side of it (offsets in (radial, side, up) of the camera's horizontal direction, metres).
HANDOVER_POSES = [(0.01, 0.0, 0.01), (0.01, 0.0, 0.015), (-0.01, 0.0, 0.015), (0.0, 0.01, 0.02), (0.0, -0.01, 0.01)]
#: Least fraction of the opening's interior that must be visible at every hand-over pose.
MIN_VISIBLE_FRACTION = 0.35


def _drive(env, target_world, steps=150, tol=1.5e-3):
    attractor = Attractor()
    for _ in range(steps):
        tip = env.peg_tip_pos_world
        if np.linalg.norm(tip - target_world) < tol:
            break
        env.step(attractor.action(tip, target_world))
    return env.peg_tip_pos_world


def _project(env, cam_id, points_world):
    """Pixels (u, v) (OpenCV: u right, v down, integer-centred) of world points in the wrist frame; in-front mask."""
    data = env.sim.data._data
    size = env.config.wrist_camera_size_px
    R = data.cam_xmat[cam_id].reshape(3, 3)  # MuJoCo camera axes: x right, y up, looking along -z
    p_cam = (np.atleast_2d(points_world) - data.cam_xpos[cam_id]) @ R
    depth = -p_cam[:, 2]
    f = (size / 2) / np.tan(np.radians(env.sim.model._model.cam_fovy[cam_id]) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = f * p_cam[:, 0] / depth + (size - 1) / 2
        v = -f * p_cam[:, 1] / depth + (size - 1) / 2
    return np.stack([u, v], axis=1), depth > 0


def _visibility(env, seg_renderer, cam_id):
    """(fraction of the opening's interior visible, whether the peg tip is in view and unoccluded) in the wrist view."""
    model, data = env.sim.model._model, env.sim.data._data
    size = env.config.wrist_camera_size_px
    env.render_wrist()  # builds the wrist renderer, whose scene options the segmentation render shares
    seg_renderer.update_scene(data, camera=cam_id, scene_option=env._wrist_renderer.option)
    seg = seg_renderer.render()  # (size, size, 2): object id, object type; top row first
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)]

    def shows(uv, in_front, prefix):
        ok = np.zeros(len(uv), dtype=bool)
        for k, ((u, v), front) in enumerate(zip(uv, in_front)):
            if not (front and -0.5 <= u < size - 0.5 and -0.5 <= v < size - 0.5):
                continue
            gid, kind = seg[int(round(v)), int(round(u))]
            ok[k] = kind == mujoco.mjtObj.mjOBJ_GEOM and names[gid].startswith(prefix)
        return ok

    half = env.config.hole_width_m / 2 - 0.002  # 2 mm in from the walls: no pixel straddles the rim
    g = np.linspace(-half, half, 15)
    gx, gy = (a.ravel() for a in np.meshgrid(g, g))
    c, s = np.cos(env.box_yaw_rad), np.sin(env.box_yaw_rad)
    opening = env.hole_pos_world + np.stack([c * gx - s * gy, s * gx + c * gy, np.zeros_like(gx)], axis=1)
    visible = shows(*_project(env, cam_id, opening), "box")
    tip_inner = env.peg_tip_pos_world + np.array([0.0, 0.0, 0.002])  # inside the peg, 2 mm above its end face
    tip_seen = shows(*_project(env, cam_id, tip_inner), "peg")
    return float(visible.mean()), bool(tip_seen[0])


@pytest.mark.parametrize("mount", ["tilted", "stock"])
def test_opening_visible_at_handover_poses(mount):
    kwargs = dict(PegInHoleConfig.TILTED_WRIST_CAMERA if mount == "tilted" else PegInHoleConfig.STOCK_WRIST_CAMERA)
    env = make_peg_in_hole(task="loose", box_placement="fixed", seed=3, ignore_done=True, **kwargs)  # OSC's reach
    try:
        env.reset()
        model, data = env.sim.model._model, env.sim.data._data
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, WRIST_CAMERA)
        size = env.config.wrist_camera_size_px
        seg_renderer = mujoco.Renderer(model, height=size, width=size)
        seg_renderer.enable_segmentation_rendering()
        # the camera's horizontal direction from the peg axis (hand +x for both mounts), and the side direction
        radial = data.cam_xpos[cam_id] - env.peg_tip_pos_world
        radial[2] = 0.0
        radial /= np.linalg.norm(radial)
        side = np.cross([0.0, 0.0, 1.0], radial)
        results = []
        for r, t, h in HANDOVER_POSES:
            target = env.hole_pos_world + r * radial + t * side + np.array([0.0, 0.0, h])
            tip = _drive(env, target)
            assert np.linalg.norm(tip - target) < 3e-3, f"the tip did not reach the hand-over pose {(r, t, h)}"
            results.append(_visibility(env, seg_renderer, cam_id))
        seg_renderer.close()
    finally:
        env.close_renderers()
        env.close()
    fractions = [f for f, _ in results]
    assert all(tip for _, tip in results), f"{mount}: the peg tip is out of view or hidden at some pose {results}"
    if mount == "tilted":
        assert min(fractions) >= MIN_VISIBLE_FRACTION, f"opening hidden at a hand-over pose: {fractions}"
    else:  # the review's finding, kept as a check that the measurement can fail
        assert min(fractions) < MIN_VISIBLE_FRACTION, f"stock mount unexpectedly sees the opening: {fractions}"


def test_stock_values_reproduce_robosuite_mount():
    from robosuite.models.robots import Panda
    from robosuite.utils.mjcf_utils import find_elements, string_to_array

    stock = find_elements(root=Panda().worldbody, tags="camera", attribs={"name": WRIST_CAMERA}, return_first=True)
    env = make_peg_in_hole(use_wrist_camera=False, **PegInHoleConfig.STOCK_WRIST_CAMERA)
    try:
        model = env.sim.model._model
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, WRIST_CAMERA)
        q_stock = string_to_array(stock.get("quat"))
        q_stock /= np.linalg.norm(q_stock)
        np.testing.assert_allclose(model.cam_pos[cam_id], string_to_array(stock.get("pos")), atol=1e-9)
        assert abs(abs(np.dot(model.cam_quat[cam_id], q_stock)) - 1.0) < 1e-6  # same rotation (q and -q)
        assert model.cam_fovy[cam_id] == pytest.approx(float(stock.get("fovy")))
    finally:
        env.close()


@pytest.mark.parametrize(
    "field, value",
    [
        ("wrist_camera_pos_hand_m", (0.1, 0.0)),
        ("wrist_camera_pos_hand_m", (0.1, float("nan"), 0.06)),
        ("wrist_camera_pos_hand_m", "0.1 0 0.06"),
        ("wrist_camera_tilt_deg", 90.0),
        ("wrist_camera_tilt_deg", -5.0),
        ("wrist_camera_tilt_deg", float("inf")),
        ("wrist_camera_tilt_deg", True),
        ("wrist_camera_fovy_deg", 0.0),
        ("wrist_camera_fovy_deg", 180.0),
        ("wrist_camera_fovy_deg", "60"),
    ],
)
def test_wrist_camera_fields_validated(field, value):
    with pytest.raises(ConfigError, match=field):
        PegInHoleConfig(**{field: value})


def test_tilt_needs_an_off_axis_position():
    with pytest.raises(ConfigError, match="wrist_camera_tilt_deg"):
        PegInHoleConfig(wrist_camera_pos_hand_m=(0.0, 0.0, 0.05), wrist_camera_tilt_deg=30.0)
    PegInHoleConfig(wrist_camera_pos_hand_m=(0.0, 0.0, 0.05), wrist_camera_tilt_deg=0.0)  # on axis, untilted: fine


def test_probe_json_tiny_budget(tmp_path):
    from guapo_robosuite.experiments.latent_probe import ProbeConfig, format_probe, probe_latent
    from guapo_robosuite.vae import BetaVAE, FrozenEncoder

    torch.manual_seed(0)
    result = probe_latent(FrozenEncoder(BetaVAE()), ProbeConfig(box_poses=3, frames_per_pose=4, max_steps_per_target=10))
    path = atomic_write_json(tmp_path / "probe.json", result)
    loaded = json.loads(path.read_text())  # strict JSON: no NaN
    assert loaded["train_frames"] + loaded["test_frames"] == 12
    assert loaded["train_frames"] > 0 and loaded["test_frames"] > 0
    for name in ("probe", "mean_baseline"):
        for key in ("lateral_rmse_mm", "lateral_median_mm", "vertical_rmse_mm", "vertical_median_mm"):
            assert np.isfinite(loaded[name][key]) and loaded[name][key] >= 0
    assert loaded["camera"]["wrist_camera_tilt_deg"] == PegInHoleConfig().wrist_camera_tilt_deg
    lo, hi = np.array(loaded["offset_range_mm"]["min"]), np.array(loaded["offset_range_mm"]["max"])
    assert np.all(hi[:2] <= 15.0 + 3.0) and np.all(lo[:2] >= -15.0 - 3.0) and hi[2] <= 40.0 + 3.0
    assert "lateral RMSE" in format_probe(loaded)


def test_probe_cli_fails_on_missing_checkpoint(tmp_path, capsys):
    rc = main(["probe-latent", "--vae", str(tmp_path / "missing.pt"), "--json", str(tmp_path / "out.json")])
    assert rc != 0
    assert not (tmp_path / "out.json").exists()


def test_probe_cli_writes_the_json_on_a_tiny_budget(vae_file, tmp_path, capsys):
    out = tmp_path / "probe.json"
    rc = main(["probe-latent", "--vae", vae_file, "--box-poses", "3", "--frames-per-pose", "4", "--json", str(out)])
    assert rc == 0
    loaded = json.loads(out.read_text())
    assert loaded["train_frames"] + loaded["test_frames"] == 12 and "lateral_rmse_mm" in loaded["probe"]
    assert "lateral RMSE" in capsys.readouterr().out
