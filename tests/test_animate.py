"""The animation: geometry of the drawing against the model's formulas, frames and files."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import shutil

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from mpl_toolkits.mplot3d import proj3d  # noqa: E402
from PIL import Image  # noqa: E402
from support.results import axis_angle_quat, make_paper_result, make_solve_result  # noqa: E402

from sphere_ocp import RobotParams  # noqa: E402
from sphere_ocp.cli import animate as cli_animate  # noqa: E402
from sphere_ocp.errors import ConfigError  # noqa: E402
from sphere_ocp.outputs import animate as out_animate  # noqa: E402
from sphere_ocp.plots import scene  # noqa: E402
from sphere_ocp.plots.animate import (  # noqa: E402
    RobotScene,
    frame_times,
    render_animation,
    trajectory_from_columns,
)

SMALL = {"dpi": 40.0, "figsize": (3.2, 3.6)}  # 128 x 144 pixel frames


# ---------------------------------------------------------------------- independent formulas
def _Rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=float)


def _Ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=float)


def _Rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=float)


def _spec_points(params: RobotParams, x, y, q1, q2, q3):
    """Wheel centres, spin axes and platform COG from the model specification's formulas."""
    R01 = _Rz(q1) @ _Rx(q2) @ _Ry(q3)
    centre = np.array([x, y, params.l + params.r])
    al = math.radians(params.alpha_deg)
    wheels, axes = [], []
    for j in range(1, 4):
        psi = math.radians(params.psi0_deg + (j - 1) * 120.0)
        u = np.array([math.cos(al) * math.cos(psi), math.cos(al) * math.sin(psi), math.sin(al)])
        a = np.array([-math.sin(al) * math.cos(psi), -math.sin(al) * math.sin(psi), math.cos(al)])
        wheels.append(R01 @ (params.l * u) + centre)
        axes.append(R01 @ a)
    cog = R01 @ np.array([0.0, 0.0, -params.L1]) + centre
    return np.array(wheels), np.array(axes), cog, R01, centre


def _rodrigues(axis, angle):
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


ODD = dataclasses.replace(RobotParams.paper(), alpha_deg=30.0, psi0_deg=17.0, L1=0.15)
STATE = {"x": 1.0, "y": 2.0, "q1": 0.3, "q2": 0.2, "q3": -0.1}


# ---------------------------------------------------------------------- result directories
@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory):
    return make_paper_result(tmp_path_factory.mktemp("paper"))


@pytest.fixture(scope="module")
def solve_dir(tmp_path_factory):
    return make_solve_result(tmp_path_factory.mktemp("solve") / "result")


def _constant_traj(state, shell=(0.0, 0.0, 0.0), wheels=(0.0, 0.0, 0.0), quat=None):
    t = np.array([0.0, 1.0])
    cols = {"t": t, "x": np.full(2, state["x"]), "y": np.full(2, state["y"])}
    for i in (1, 2, 3):
        cols[f"q{i}"] = np.full(2, state[f"q{i}"])
    if quat is None:
        for i, v in zip((4, 5, 6), shell, strict=True):
            cols[f"q{i}"] = np.full(2, v)
    else:
        for c, v in zip("wxyz", quat, strict=True):
            cols[f"quat_{c}"] = np.full(2, v)
    for j, v in zip((7, 8, 9), wheels, strict=True):
        cols[f"q{j}"] = np.full(2, v)
    return trajectory_from_columns(cols)


# ---------------------------------------------------------------------- geometry
@pytest.mark.parametrize("params", [RobotParams.paper(), ODD], ids=["paper", "odd"])
def test_scene_points_match_the_model_kinematics(params):
    s = STATE
    pose = scene.Pose.from_angles(s["x"], s["y"], (s["q1"], s["q2"], s["q3"]))
    wheels, axes, cog, R01, centre = _spec_points(params, **s)
    np.testing.assert_allclose(scene.wheel_centres(pose, params), wheels, atol=1e-14)
    np.testing.assert_allclose(scene.wheel_axes(pose, params), axes, atol=1e-14)
    np.testing.assert_allclose(scene.platform_cog(pose, params), cog, atol=1e-14)
    np.testing.assert_allclose(scene.shell_centre(pose, params), centre)
    # the platform is the triangle through the wheel centres; the rod ends at the COG
    np.testing.assert_allclose(scene.platform_outline(pose, params)[:3], wheels, atol=1e-14)
    np.testing.assert_allclose(scene.platform_rod(pose, params)[-1], cog, atol=1e-14)


@pytest.mark.parametrize("params", [RobotParams.paper(), ODD], ids=["paper", "odd"])
def test_wheels_are_circles_of_radius_r_normal_to_their_axes_touching_the_shell(params):
    s = STATE
    angles = (0.4, -1.3, 2.9)
    pose = scene.Pose.from_angles(s["x"], s["y"], (s["q1"], s["q2"], s["q3"]), wheels=angles)
    wheels, axes, _, R01, centre = _spec_points(params, **s)
    for j in range(3):
        rim = scene.wheel_rim(pose, params, j)
        rel = rim - wheels[j]
        np.testing.assert_allclose(np.linalg.norm(rel, axis=1), params.r, atol=1e-14)
        np.testing.assert_allclose(rel @ axes[j], 0.0, atol=1e-14)
        # the rim reaches the shell (radius R = l + r) at exactly one point, never beyond
        dist = np.linalg.norm(rim - centre, axis=1)
        assert dist.max() == pytest.approx(params.R, abs=1e-4)
        assert np.all(dist <= params.R + 1e-12)
        # the spoke turns by q_{7+j} about a_j, from the direction of the contact
        c, tip = scene.wheel_spoke(pose, params, j)
        np.testing.assert_allclose(c, wheels[j], atol=1e-14)
        radial = (wheels[j] - centre) / params.l
        drive = np.cross(axes[j], radial)
        np.testing.assert_allclose((tip - c) @ radial, params.r * math.cos(angles[j]), atol=1e-14)
        np.testing.assert_allclose((tip - c) @ drive, params.r * math.sin(angles[j]), atol=1e-14)


def test_shell_lines_follow_R02_from_euler_angles_and_from_the_quaternion():
    p = RobotParams.paper()
    s = STATE
    shell = (0.7, -0.4, 1.1)
    R02 = _Rz(shell[0]) @ _Rx(shell[1]) @ _Ry(shell[2])
    pose = scene.Pose.from_angles(s["x"], s["y"], (0, 0, 0), shell=shell)
    centre = np.array([s["x"], s["y"], p.R])
    np.testing.assert_allclose(scene.shell_pole(pose, p), centre + p.R * R02[:, 2], atol=1e-14)
    mer = scene.shell_meridians(pose, p, n_lines=4, n=9)
    np.testing.assert_allclose(np.linalg.norm(mer - centre, axis=-1), p.R, atol=1e-14)
    # meridian 0 at its middle point crosses the shell's own +x axis
    np.testing.assert_allclose(mer[0, 4], centre + p.R * R02[:, 0], atol=1e-14)
    band = scene.shell_parallel(pose, p, 0.0)
    np.testing.assert_allclose((band - centre) @ R02[:, 2], 0.0, atol=1e-14)
    # the quaternion path: a rotation given by axis and angle, checked with Rodrigues' formula
    axis, angle = np.array([0.3, -0.5, 0.8]), 2.2
    np.testing.assert_allclose(
        scene.quat_to_rot(axis_angle_quat(axis, angle)), _rodrigues(axis, angle), atol=1e-14
    )
    traj = _constant_traj(s, quat=axis_angle_quat(axis, angle))
    np.testing.assert_allclose(traj.pose_at(0.5).R02, _rodrigues(axis, angle), atol=1e-14)
    traj = _constant_traj(s, shell=shell)
    np.testing.assert_allclose(traj.pose_at(0.5).R02, R02, atol=1e-14)


def test_drawn_artists_project_like_the_model_points():
    """What the 3-D axes draw is where the spec puts the wheels and the COG."""
    p = ODD
    traj = _constant_traj(STATE, shell=(0.2, 0.1, -0.3), wheels=(0.1, 0.2, 0.3))
    wheels, _, cog, _, _ = _spec_points(p, **STATE)
    sc = RobotScene(traj, p, **SMALL)
    try:
        sc.update(0.5)
        sc.fig.canvas.draw()
        M = sc.ax.get_proj()
        for artist, pts in ((sc.wheel_centres, wheels), (sc.cog, cog[None, :])):
            xs, ys, zs = artist.get_data_3d()
            np.testing.assert_allclose(np.column_stack([xs, ys, zs]), pts, atol=1e-14)
            px, py, _ = proj3d.proj_transform(pts[:, 0], pts[:, 1], pts[:, 2], M)
            np.testing.assert_allclose(artist.get_xdata(), px, atol=1e-12)
            np.testing.assert_allclose(artist.get_ydata(), py, atol=1e-12)
        # each wheel's spoke starts at its centre; the strip's cursor is at t
        for j in range(3):
            xs, ys, zs = sc.spokes[j].get_data_3d()
            np.testing.assert_allclose([xs[0], ys[0], zs[0]], wheels[j], atol=1e-14)
        assert list(sc.cursor.get_xdata()) == [0.5, 0.5]
    finally:
        sc.close()


# ---------------------------------------------------------------------- frames and files
def test_frame_times_include_both_ends():
    assert len(frame_times(0.0, 1.0, 10, 1.0)) == 11
    assert len(frame_times(0.0, 1.0, 10, 2.0)) == 6
    assert len(frame_times(0.0, 10.0, 20, 0.5)) == 401
    np.testing.assert_allclose(frame_times(2.0, 1.0, 4, 1.0), [2.0, 2.25, 2.5, 2.75, 3.0])
    with pytest.raises(ConfigError):
        frame_times(0.0, 1.0, 0, 1.0)


@pytest.mark.parametrize("fps, speed, frames", [(10, 1.0, 11), (6, 2.0, 4)])
@pytest.mark.slow
def test_gif_of_a_paper_run_has_the_expected_frames_and_size(
    paper_dir, tmp_path, fps, speed, frames
):
    seen = []
    out = tmp_path / "anim.gif"
    info = out_animate.animate_result(
        paper_dir, out, fps=fps, speed=speed, progress=lambda k, n: seen.append((k, n)), **SMALL
    )
    assert info.n_frames == frames == math.floor(1.0 * fps / speed) + 1
    assert seen == [(k, frames) for k in range(1, frames + 1)]
    with Image.open(out) as im:
        assert im.n_frames == frames
        assert im.size == (128, 144)
        assert im.info.get("duration") == pytest.approx(1000.0 / fps, abs=10)


def test_solve_result_uses_the_quaternion_limits_and_reference(solve_dir, tmp_path):
    res = out_animate.load_result(solve_dir)
    assert res.kind == "solve" and res.problem_path == solve_dir.parent / "problem.yaml"
    assert res.info["scheme"] == "radau"
    traj = out_animate.load_trajectory(res)
    assert traj.shell_quat is not None and traj.shell_euler is None
    np.testing.assert_allclose(traj.tau_limit, [0.5, 0.5, 0.5])
    np.testing.assert_allclose(traj.reference[:, 0], res.columns["x_ref"])
    # rolling: the quaternion carries the rotation about (-vy, vx, 0) by |v| t / R
    p = out_animate.robot_for_result(res)
    t = 0.37
    w = np.array([-0.2, 0.3, 0.0]) / p.R
    np.testing.assert_allclose(traj.pose_at(t).R02, _rodrigues(w, np.linalg.norm(w) * t), atol=1e-6)
    info = render_animation(traj, p, tmp_path / "s.gif", fps=8, **SMALL)
    with Image.open(tmp_path / "s.gif") as im:
        assert im.n_frames == info.n_frames == 5


def test_wheel_angles_from_rates_when_the_angles_are_missing(solve_dir):
    res = out_animate.load_result(solve_dir)
    cols = {k: v for k, v in res.columns.items() if k not in ("q7", "q8", "q9")}
    traj = trajectory_from_columns(cols)
    np.testing.assert_allclose(
        traj.wheels, np.column_stack([res.columns[f"q{j}"] for j in (7, 8, 9)]), atol=1e-9
    )


def _parse(argv):
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command", required=True)
    cli_animate.add_parser(sub)
    return parser.parse_args(argv)


def test_cli_animate_writes_a_gif_and_reports_progress(paper_dir, tmp_path, capsys):
    out = tmp_path / "cli.gif"
    args = _parse(
        ["animate", str(paper_dir), "--out", str(out), "--fps", "4", "--dpi", "30", "--speed", "2"]
    )
    assert cli_animate.run(args) == 0
    captured = capsys.readouterr()
    assert "rendering frame 3/3" in captured.err
    assert "3 frames" in captured.out
    with Image.open(out) as im:
        assert im.n_frames == 3 and im.size == (192, 216)


def test_cli_animate_refuses_bad_input(paper_dir, tmp_path, monkeypatch):
    with pytest.raises(SystemExit):
        _parse(["animate", str(paper_dir), "--out", "a.gif", "--fps", "0"])
    with pytest.raises(ConfigError, match="gif or .mp4"):
        cli_animate.run(_parse(["animate", str(paper_dir), "--out", str(tmp_path / "a.avi")]))
    with pytest.raises(ConfigError, match="result directory not found"):
        cli_animate.run(_parse(["animate", str(tmp_path / "nope"), "--out", "a.gif"]))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ConfigError, match="no result CSV"):
        out_animate.load_result(empty)
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(ConfigError, match="apt-get install ffmpeg"):
        cli_animate.run(_parse(["animate", str(paper_dir), "--out", str(tmp_path / "a.mp4")]))
    assert not (tmp_path / "a.mp4").exists()


def test_missing_shell_orientation_is_a_config_error():
    cols = {"t": np.array([0.0, 0.1]), "x": np.zeros(2), "y": np.zeros(2)}
    cols.update({f"q{i}": np.zeros(2) for i in (1, 2, 3)})
    with pytest.raises(ConfigError, match="shell orientation"):
        trajectory_from_columns(cols, source="x.csv")
    with pytest.raises(ConfigError, match="missing column 'q3'"):
        trajectory_from_columns({k: v for k, v in cols.items() if k != "q3"})


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg not installed")
@pytest.mark.slow
def test_mp4_with_ffmpeg(paper_dir, tmp_path):
    info = out_animate.animate_result(paper_dir, tmp_path / "a.mp4", fps=4, dpi=50.0)
    assert info.n_frames == 5 and (tmp_path / "a.mp4").stat().st_size > 0
    if shutil.which("ffprobe"):
        import subprocess

        probe = subprocess.run(
            ["ffprobe", "-v", "error", "-select_streams", "v:0", "-count_frames",
             "-show_entries", "stream=nb_read_frames,width,height", "-of", "csv=p=0",
             str(tmp_path / "a.mp4")],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        assert probe.stdout.strip() == "320,360,5"


def test_summary_json_of_the_result_is_read(paper_dir):
    res = out_animate.load_result(paper_dir)
    assert res.kind == "paper" and res.problem is None
    assert json.loads((paper_dir / "summary.json").read_text())["robot"]["l"] == 0.25
    assert out_animate.robot_for_result(res) == RobotParams.paper()
    assert out_animate.torque_limits(res) is None  # the paper's bounds are claims, not limits
    ref = out_animate.reference_path(res)
    np.testing.assert_allclose(ref[:, 0], res.columns["x"], atol=1e-12)
    np.testing.assert_allclose(ref[:, 1], res.columns["y"], atol=1e-12)


def test_quaternion_signs_are_made_continuous_before_interpolating(solve_dir):
    from sphere_ocp.io import read_csv

    cols = read_csv(solve_dir / "solution.csv")
    ref = trajectory_from_columns(cols)
    flipped = dict(cols)
    sign = np.where(np.arange(len(cols["t"])) % 2 == 0, 1.0, -1.0)  # q and -q alternate
    for c in "wxyz":
        flipped[f"quat_{c}"] = cols[f"quat_{c}"] * sign
    traj = trajectory_from_columns(flipped)
    for t in (0.005, 0.123, 0.4449):
        np.testing.assert_allclose(traj.pose_at(t).R02, ref.pose_at(t).R02, atol=1e-12)
