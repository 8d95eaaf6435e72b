"""Rendering cell runs: the recorder leaves the physics alone, videos decode with the stated
frame count, fps and size, the separation marker sits at the trial's ``t_fail_s``, stills are
multi-exposures, and a missing GL backend is exit 2 with the message."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from gompst.cell.executor import Executor
from gompst.cell.render import MotionRecorder, SceneRenderer, drawn_pose, fit_camera
from gompst.cell.video import (
    MediaInputError,
    TracePanel,
    VideoSettings,
    frame_times,
    record_trial,
    render_still,
    render_video,
    shared_camera,
)
from gompst.config import REPO_ROOT
from gompst.gl import choose_backend
from gompst.planner.trajectory import Trajectory
from gompst.problem import load_problem

PROBLEM = REPO_ROOT / "conf" / "problem" / "files" / "transport_0.8m.yaml"
TINY = VideoSettings(width=96, height=64, panel_height=64, fps=20.0, slow_motion=1.0, crf=35)


def _swing(problem, amplitude_rad: float, duration_s: float, dt: float = 0.024) -> Trajectory:
    """Min-jerk rotation of the base joint from the problem's start (rest to rest)."""
    n = round(duration_s / dt)
    tau = np.linspace(0.0, 1.0, n + 1)[:, None]
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration_s
    sdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration_s**2
    step = np.zeros(6)
    step[0] = amplitude_rad
    return Trajectory(dt, np.asarray(problem.start_q) + step * s, step * sd, step * sdd)


@pytest.fixture(scope="module")
def problem():
    return load_problem(PROBLEM)


@pytest.fixture(scope="module")
def executor(robot, cell, problem):
    return Executor(robot, cell, problem.obstacles, problem.footprint_m, problem.density_kg_m3,
                    hold_s=0.2)  # fmt: skip


@pytest.fixture(scope="module")
def gentle(problem):
    return _swing(problem, 0.2, 0.48)


@pytest.fixture(scope="module")
def violent(problem):
    return _swing(problem, 0.35, 0.24)


def test_recording_does_not_change_the_run(executor, gentle, violent):
    for traj in (gentle, violent):
        plain, rec_plain = executor.run_trial(traj, 1.5, 0, 3, keep_record=True)
        recorder = MotionRecorder(executor.scene(1.5), 0.01)
        seen, rec_seen = executor.run_trial(traj, 1.5, 0, 3, keep_record=True, observer=recorder)
        assert seen == plain
        for name in ("joint_q", "pressure_pa", "manifold_pa", "separation_m", "cup_pa"):
            np.testing.assert_array_equal(getattr(rec_seen, name), getattr(rec_plain, name))
        motion = recorder.motion()
        assert len(motion) == pytest.approx(rec_plain.truth_t[-1] / 0.01, abs=1.5)
        assert np.all(np.diff(motion.t_s) > 0.0)


def test_video_has_the_stated_frames_fps_and_size(tmp_path, executor, gentle):
    result, footage = record_trial(executor, gentle, 1.5, 0, 3, TINY, "gentle")
    assert result.outcome.value == "held"
    path = tmp_path / "gentle.mp4"
    info = render_video([footage, footage], path, TINY, progress=False)
    expected = len(frame_times([footage], TINY))
    assert expected == math.floor((footage.end_s + TINY.lead_s) * TINY.fps + 1e-9) + 1
    assert info.frames == expected
    with imageio.get_reader(path, "ffmpeg") as reader:
        meta = reader.get_meta_data()
        frames = [f for f in reader]
    assert meta["fps"] == pytest.approx(TINY.fps)
    assert meta["codec"] == "h264"
    assert len(frames) == expected
    two_panels = (TINY.height + TINY.panel_height, 2 * TINY.width + 4, 3)
    assert frames[0].shape == two_panels
    assert (info.height, info.width) == two_panels[:2]
    # the arm moves: the first and the last frame differ
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0


def test_separation_marker_at_the_trials_t_fail(executor, violent):
    result, footage = record_trial(executor, violent, 1.5, 0, 3, TINY, "violent")
    assert result.outcome.value == "dropped"
    assert footage.t_fail_s == result.t_fail_s
    times = frame_times([footage], TINY)
    panel = TracePanel(footage, (times[0], times[-1]), TINY)
    assert panel.separation_marker_s == pytest.approx(result.t_fail_s, abs=1e-12)
    before = panel.draw(result.t_fail_s - 0.05)
    after = panel.draw(result.t_fail_s + 0.05)
    assert before.shape == (TINY.panel_height, TINY.width, 3)
    assert np.any(before != after)  # the clock text turns red: SEPARATED
    assert "SEPARATED" in panel._clock.get_text()


def test_lip_exaggeration_moves_the_drawn_block_only(executor, gentle, robot):
    scene = executor.scene(1.5)
    recorder = MotionRecorder(scene, 0.05)
    _, record = executor.run_trial(gentle, 1.5, 0, 3, keep_record=True, observer=recorder)
    motion = recorder.motion()
    p_static = record.extras["p_cup_static_pa"]
    height = robot.gripper.cup_height_m
    true = drawn_pose(scene, motion, 3, 1.0, 101325.0, p_static, height)
    big = drawn_pose(scene, motion, 3, 5.0, 101325.0, p_static, height)
    np.testing.assert_array_equal(true.qpos, motion.qpos[3])
    np.testing.assert_allclose(true.cups.lip, motion.contact_w[3])
    bq = scene.block_qpos
    shift = big.qpos[bq : bq + 3] - true.qpos[bq : bq + 3]
    np.testing.assert_allclose(big.cups.lip - true.cups.lip, np.tile(shift, (4, 1)), atol=1e-12)
    # held under vacuum: the lips are compressed, and 5x more so as drawn
    lips = np.linalg.norm(true.cups.lip - true.cups.base, axis=1)
    drawn = np.linalg.norm(big.cups.lip - big.cups.base, axis=1)
    assert np.all(lips < height)
    assert np.all(drawn < lips)
    assert np.all(true.cups.vacuum > 0.9)
    with pytest.raises(ValueError, match="exaggeration"):
        drawn_pose(scene, motion, 3, 0.5, 101325.0, p_static, height)


def test_multi_exposure_still_differs_from_a_single_frame(tmp_path, executor, violent):
    _, footage = record_trial(executor, violent, 1.5, 0, 3, TINY, "violent")
    still = imageio.imread(render_still(footage, tmp_path / "s.png", TINY, exposures=4, scale=1))
    camera = shared_camera([footage], TINY)
    with SceneRenderer(footage.scene, TINY.width, TINY.height) as renderer:
        single = renderer.render(footage.pose_at(footage.t_fail_s, TINY.exaggeration), camera.mjv())
    assert still.shape == single.shape
    assert np.mean(np.any(still != single, axis=2)) > 0.01
    # the separation exposure is outlined in red
    red = (still[..., 0] > 200) & (still[..., 1] < 60) & (still[..., 2] < 60)
    assert red.sum() > 5


def test_camera_sees_every_point():
    rng = np.random.default_rng(5)
    points = rng.uniform([0.3, -0.5, 0.0], [0.6, 0.5, 0.4], size=(50, 3))
    view = fit_camera(points, np.zeros(3), aspect=4 / 3)
    az, el = math.radians(view.azimuth_deg), math.radians(view.elevation_deg)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    eye = np.asarray(view.lookat) - view.distance * forward
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = points - eye
    depth = rel @ forward
    tan_half = math.tan(math.radians(45.0) / 2)
    assert np.all(depth > 0)
    assert np.all(np.abs(rel @ up) / depth <= tan_half)
    assert np.all(np.abs(rel @ right) / depth <= tan_half * 4 / 3)
    assert forward[0] < 0  # the path lies at +x of the robot: the camera looks back at it


def test_settings_are_validated():
    with pytest.raises(MediaInputError, match="width"):
        VideoSettings(width=95).validate()
    with pytest.raises(MediaInputError, match="slow_motion"):
        VideoSettings(slow_motion=0.5).validate()
    with pytest.raises(MediaInputError, match="unknown"):
        VideoSettings.from_config({"widht": 100})


def test_backend_choice():
    assert choose_backend({"MUJOCO_GL": "osmesa"}, lambda name: None) == "osmesa"
    assert choose_backend({}, lambda name: "lib" if name == "EGL" else None) == "egl"
    assert choose_backend({}, lambda name: "lib" if name == "OSMesa" else None) == "osmesa"
    assert choose_backend({}, lambda name: None) is None


def test_execute_video_command_and_missing_backend(tmp_path, gentle):
    gentle.save(tmp_path / "t.npz")
    gompst = str(Path(sys.executable).parent / "gompst")  # the installed command
    argv = [gompst, "execute", "--traj", str(tmp_path / "t.npz"),
            "--problem", str(PROBLEM), "--mass", "1.5", "--trials", "1",
            "--video", str(tmp_path / "v.mp4"), "--width", "96", "--height", "64",
            "--fps", "10", "--no-closeup"]  # fmt: skip
    env = {**os.environ, "MUJOCO_GL": "disable"}
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2, proc.stderr
    assert "MUJOCO_GL" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "v.mp4").exists()


def test_execute_and_lift_commands_write_videos(tmp_path, violent, capsys):
    import json

    from gompst.cli import main

    violent.save(tmp_path / "t.npz")
    small = ["--width", "96", "--height", "64", "--fps", "10", "--slow-motion", "1"]
    code = main(
        ["execute", "--traj", str(tmp_path / "t.npz"), "--problem", str(PROBLEM), "--mass", "1.5",
         "--trials", "2", "--seed", "4", "--video", str(tmp_path / "e.mp4"), "--video-trial", "1",
         "--still", str(tmp_path / "e.png"), *small]
    )  # fmt: skip
    payload = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 0
    video = payload["video"]
    assert video["trial"] == 1
    assert video["t_fail_s"] == payload["outcomes"][1]["t_fail_s"]
    with imageio.get_reader(tmp_path / "e.mp4", "ffmpeg") as reader:
        assert reader.count_frames() == video["frames"]
    assert (tmp_path / "e.png").read_bytes()[:4] == b"\x89PNG"
    code = main(
        ["lift", "--mass", "1.5", "--angle-deg", "0", "--a-max", "4", "--j-max", "40",
         "--video", str(tmp_path / "l.mp4"), *small]
    )  # fmt: skip
    payload = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 0
    assert payload["video"]["frames"] > 10
    assert main(["lift", "--mass", "1.5", "--angle-deg", "0", "--a-max", "4", "--j-max", "40",
                 "--video", str(tmp_path / "l.avi")]) == 2  # fmt: skip
