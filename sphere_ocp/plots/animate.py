"""3-D animation of a result: shell, platform, wheels, ground trace and a torque strip.

It reads a sampled motion (the columns of a result CSV) and draws it; it never
computes one. The geometry comes from :mod:`sphere_ocp.plots.scene`.

Frames are rendered in simulated time ``t0 + k * speed / fps`` for
``k = 0 .. floor(duration * fps / speed)``: both ends are included, so a
1 s result at 10 frames/s and speed 1 gives 11 frames. The state between two
samples is interpolated linearly (the quaternion is renormalised).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from numpy.typing import ArrayLike
from PIL import Image

from sphere_ocp import schema
from sphere_ocp.errors import ConfigError
from sphere_ocp.model.params import RobotParams
from sphere_ocp.plots import scene
from sphere_ocp.plots.annotations import Annotations, ground_circles
from sphere_ocp.state import WHEELS as WHEELS  # re-exported, the wheel list's owner is state

log = logging.getLogger(__name__)

WHEEL_COLOURS = ("tab:red", "tab:green", "tab:blue")

SHELL_EULER: tuple[str, ...] = tuple(name for name, _ in schema.SHELL_EULER_COLUMNS)

#: Column names accepted for the reference path, in order of preference (the first
#: pair is the one a solve writes).
REFERENCE_COLUMNS = (
    (schema.REFERENCE_COLUMNS[0][0], schema.REFERENCE_COLUMNS[1][0]),
    ("xref", "yref"),
    ("x_reference", "y_reference"),
    ("ref_x", "ref_y"),
    ("x_des", "y_des"),
)

#: Signature of a progress callback: ``progress(k, n)`` after frame k (1-based) of n.
ProgressCallback = Callable[[int, int], None]


@dataclass(frozen=True)
class Trajectory:
    """A sampled motion, as the animation needs it (arrays on the time grid ``t``).

    Attributes
    ----------
    t : (n,) [s]
    x, y : (n,) shell centre [m]
    platform : (n, 3) q1, q2, q3 [rad]
    shell_quat : (n, 4) or None
        Shell orientation as scalar-first unit quaternions, if the result has them.
    shell_euler : (n, 3) or None
        q4, q5, q6 [rad], used when there is no quaternion.
    wheels : (n, 3) q7, q8, q9 [rad]
    tau : (n, 3) or None, motor torques [N m]
    tau_limit : (3,) or None, symmetric torque limits |tau_j| <= tau_limit_j [N m]
    reference : (m, 2) or None, the reference path (x, y) [m]
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    platform: np.ndarray
    wheels: np.ndarray
    shell_quat: np.ndarray | None = None
    shell_euler: np.ndarray | None = None
    tau: np.ndarray | None = None
    tau_limit: np.ndarray | None = None
    reference: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """Length of the motion [s]."""
        return float(self.t[-1] - self.t[0])

    def pose_at(self, t: float) -> scene.Pose:
        """The pose at time ``t`` [s] (clamped to the grid), linearly interpolated."""
        tt = float(np.clip(t, self.t[0], self.t[-1]))

        def interp(arr: np.ndarray) -> np.ndarray:
            return np.array([np.interp(tt, self.t, arr[:, i]) for i in range(arr.shape[1])])

        if self.shell_quat is not None:
            R02 = scene.quat_to_rot(interp(self.shell_quat))
        elif self.shell_euler is not None:
            R02 = scene.rot_zxy(*interp(self.shell_euler))
        else:
            R02 = np.eye(3)
        return scene.Pose(
            x=float(np.interp(tt, self.t, self.x)),
            y=float(np.interp(tt, self.t, self.y)),
            R01=scene.rot_zxy(*interp(self.platform)),
            R02=R02,
            wheel_angles=interp(self.wheels),
        )


def _column(cols: Mapping[str, np.ndarray], name: str, source: str) -> np.ndarray:
    if name not in cols:
        raise ConfigError(
            f"missing column '{name}' (columns found: {', '.join(cols)})", file=source or None
        )
    return np.asarray(cols[name], dtype=float)


def trajectory_from_columns(
    cols: Mapping[str, np.ndarray],
    *,
    tau_limit=None,
    reference: np.ndarray | None = None,
    source: str = "",
) -> Trajectory:
    """Build a :class:`Trajectory` from the columns of a result CSV.

    Parameters
    ----------
    cols : mapping
        Column name (without unit) to values, as :func:`sphere_ocp.io.read_csv` returns.
        Needed: ``t, x, y, q1, q2, q3``. The shell orientation comes from
        ``quat_w, quat_x, quat_y, quat_z`` if present, else from ``q4, q5, q6``
        (missing ``q5, q6`` are taken as 0). The wheel angles come from
        ``q7..q9``, else from integrating ``dq7..dq9``, else they are 0.
        Torques from ``tau7..tau9`` and a reference from ``x_ref, y_ref`` (or
        the other names in :data:`REFERENCE_COLUMNS`) are optional.
    tau_limit : float or sequence of 3 floats, optional
        Torque limits [N m] to draw in the strip.
    reference : (m, 2) array, optional
        A reference path to draw when the columns carry none.
    source : str
        File name for error messages.

    Raises
    ------
    ConfigError
        If a needed column is missing or the time grid is not increasing.
    """
    t = _column(cols, schema.TIME_COLUMN, source)
    if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
        raise ConfigError("expected at least 2 rows with increasing 't'", file=source or None)
    x, y = _column(cols, "x", source), _column(cols, "y", source)
    platform = np.column_stack([_column(cols, n, source) for n in schema.PLATFORM_COLUMNS])
    quat = euler = None
    qnames = schema.SHELL_QUAT_COLUMNS
    if all(n in cols for n in qnames):
        quat = np.column_stack([_column(cols, n, source) for n in qnames])
        norms = np.linalg.norm(quat, axis=1)
        bad = ~np.isfinite(norms) | (norms == 0.0)
        if np.any(bad):
            raise ConfigError(
                f"zero or non-finite shell quaternion at t = {t[np.argmax(bad)]:g} s",
                file=source or None,
            )
        quat = quat / norms[:, None]
        # q and -q are the same rotation: pick the signs that make the samples
        # continuous, so that interpolating between two of them stays near the unit sphere.
        flips = np.sum(quat[1:] * quat[:-1], axis=1) < 0.0
        sign = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])
        quat = quat * sign[:, None]
    elif SHELL_EULER[0] in cols:
        euler = np.column_stack(
            [np.asarray(cols.get(n, np.zeros_like(t)), dtype=float) for n in SHELL_EULER]
        )
    else:
        raise ConfigError(
            "no shell orientation: expected columns quat_w, quat_x, quat_y, quat_z or q4, q5, q6",
            file=source or None,
        )
    if all(n in cols for n in schema.WHEEL_ANGLE_COLUMNS):
        wheels = np.column_stack([_column(cols, n, source) for n in schema.WHEEL_ANGLE_COLUMNS])
    elif all(n in cols for n in schema.WHEEL_RATE_COLUMNS):
        rates = np.column_stack([_column(cols, n, source) for n in schema.WHEEL_RATE_COLUMNS])
        steps = 0.5 * (rates[1:] + rates[:-1]) * np.diff(t)[:, None]
        wheels = np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    else:
        log.warning("%s: no wheel angles or rates; the spokes stay still", source or "result")
        wheels = np.zeros((len(t), 3))
    tau = None
    if all(n in cols for n in schema.TORQUE_COLUMNS):
        tau = np.column_stack([_column(cols, n, source) for n in schema.TORQUE_COLUMNS])
    ref = None
    for xn, yn in REFERENCE_COLUMNS:
        if xn in cols and yn in cols:
            ref = np.column_stack([cols[xn], cols[yn]]).astype(float)
            break
    if ref is None and reference is not None:
        ref = np.asarray(reference, dtype=float).reshape(-1, 2)
    lim = None
    if tau_limit is not None:
        lim = np.broadcast_to(np.abs(np.asarray(tau_limit, dtype=float)), (3,)).copy()
    return Trajectory(
        t=t,
        x=x,
        y=y,
        platform=platform,
        wheels=wheels,
        shell_quat=quat,
        shell_euler=euler,
        tau=tau,
        tau_limit=lim,
        reference=ref,
    )


def frame_times(t0: float, duration: float, fps: float, speed: float = 1.0) -> np.ndarray:
    """Simulated times [s] of the frames: ``t0 + k speed / fps``, both ends included.

    The number of frames is ``floor(duration * fps / speed) + 1``.

    Raises
    ------
    ConfigError
        If ``fps`` or ``speed`` is not positive.
    """
    if not fps > 0 or not speed > 0:
        raise ConfigError(f"fps and speed must be positive, got fps={fps!r}, speed={speed!r}")
    n = int(math.floor(duration * fps / speed + 1e-9)) + 1
    return t0 + np.arange(n) * (speed / fps)


class RobotScene:
    """The figure of the animation: a 3-D view above a torque strip.

    Build it once, then call :meth:`update` with each frame's time. The
    artists are attributes so that tests can read back what was drawn:
    ``wheel_centres`` and ``cog`` are markers at those points, ``rims``,
    ``spokes``, ``axes_lines`` one line per wheel, ``meridians`` and ``band``
    the shell's lines, ``platform_edge`` the triangle through the wheel centres,
    ``rod`` the rod to the centre of gravity.

    Parameters
    ----------
    traj : Trajectory
    params : RobotParams
    figsize : (float, float)
        Figure size [inch]; the frame size in pixels is ``figsize * dpi``.
    dpi : float
    window : float, optional
        Half-width of the 3-D view around the shell centre [m] (default ``1.2 R``).
        The view follows the robot; the ground trace is cut to the window.
    annotations : Annotations, optional
        Keep-out zones (edge and margin) and via-points, drawn on the ground.
    """

    def __init__(
        self,
        traj: Trajectory,
        params: RobotParams,
        *,
        figsize: tuple[float, float] = (6.4, 7.2),
        dpi: float = 100.0,
        window: float | None = None,
        annotations: Annotations | None = None,
    ):
        self.traj = traj
        self.params = params
        self.annotations = Annotations() if annotations is None else annotations
        self.window = 1.2 * params.R if window is None else float(window)
        # A figure of its own with an Agg canvas: no pyplot, no backend to select.
        self.fig = Figure(figsize=figsize, dpi=dpi)
        FigureCanvasAgg(self.fig)
        grid = self.fig.add_gridspec(2, 1, height_ratios=(3.2, 1.0), hspace=0.12)
        self.ax = self.fig.add_subplot(grid[0], projection="3d")
        self.ax_tau = self.fig.add_subplot(grid[1])
        self.fig.subplots_adjust(left=0.12, right=0.97, top=0.97, bottom=0.08)
        self._build_3d()
        self._build_strip()
        self.update(float(traj.t[0]))

    # ------------------------------------------------------------------ building
    def _build_3d(self) -> None:
        ax = self.ax
        ax.set_box_aspect((1.0, 1.0, 1.0), zoom=1.15)
        ax.view_init(elev=22.0, azim=-60.0)
        ax.set_xlabel("x [m]", labelpad=-4)
        ax.set_ylabel("y [m]", labelpad=-4)
        ax.set_zlabel("z [m]", labelpad=-4)
        ax.tick_params(labelsize=6, pad=0)
        # Few ticks: text is most of the drawing time of a frame.
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(3))
        nan3 = np.full((2, 3), np.nan)

        def line(**kw):
            (ln,) = ax.plot(nan3[:, 0], nan3[:, 1], nan3[:, 2], **kw)
            return ln

        tr = self.traj
        self.trace_planned = line(color="0.6", lw=1.0, label="path")
        self.trace_done = line(color="k", lw=1.6, label="travelled")
        self.trace_ref = line(color="tab:orange", lw=1.0, ls="--", label="reference")
        self.contact = line(color="k", marker="x", ms=5, ls="none")
        self.meridians = [line(color="0.55", lw=0.6) for _ in range(8)]
        self.meridians[0].set(color="tab:purple", lw=1.8)
        self.band = line(color="tab:cyan", lw=3.0, alpha=0.9)
        self.band_edges = [line(color="tab:cyan", lw=0.8, alpha=0.9) for _ in range(2)]
        self.pole = line(color="tab:purple", marker="o", ms=4, ls="none")
        self.platform_face = Poly3DCollection(
            [np.zeros((3, 3))], facecolor="tan", edgecolor="none", alpha=0.55
        )
        ax.add_collection3d(self.platform_face)
        self.platform_edge = line(color="saddlebrown", lw=1.5)
        self.rod = line(color="saddlebrown", lw=2.5)
        self.cog = line(color="saddlebrown", marker="o", ms=8, ls="none", mfc="gold")
        self.rims = [line(color=c, lw=1.5) for c in WHEEL_COLOURS]
        self.spokes = [line(color=c, lw=2.0) for c in WHEEL_COLOURS]
        self.axes_lines = [line(color=c, lw=1.0, ls=":") for c in WHEEL_COLOURS]
        self.wheel_centres = line(color="k", marker="o", ms=3, ls="none")
        # Static ground lines (clipped to the view window at each frame).
        self._planned_xy = np.column_stack([tr.x, tr.y])
        self._ref_xy = tr.reference
        if self._ref_xy is None:
            self.trace_ref.set_visible(False)
        # Keep-out zones (edge and margin) and via-points on the ground, clipped likewise.
        self._ground = ground_circles(self.annotations)
        self.ground_lines = [line(color=c, lw=1.0, ls=ls) for _, c, ls in self._ground]
        self.time_text = ax.text2D(0.02, 0.95, "", transform=ax.transAxes, fontsize=8)

    def _build_strip(self) -> None:
        ax, tr = self.ax_tau, self.traj
        ax.tick_params(labelsize=7)
        ax.yaxis.set_major_locator(MaxNLocator(4))
        ax.set_xlim(tr.t[0], tr.t[-1])
        ax.set_xlabel("t [s]", fontsize=8, labelpad=1)
        ax.set_ylabel("torque [N m]", fontsize=8)
        ax.grid(True, lw=0.4)
        if tr.tau is None:
            ax.text(
                0.5,
                0.5,
                "no torque columns in this result",
                ha="center",
                va="center",
                transform=ax.transAxes,
                fontsize=8,
            )
        else:
            for i, (name, c) in enumerate(zip(schema.TORQUE_COLUMNS, WHEEL_COLOURS, strict=True)):
                ax.plot(tr.t, tr.tau[:, i], color=c, lw=1.0, label=name)
        if tr.tau_limit is not None:
            lims = tr.tau_limit
            if np.allclose(lims, lims[0]):
                for s in (-1, 1):
                    ax.axhline(s * lims[0], color="k", ls="--", lw=0.8)
            else:
                for i, c in enumerate(WHEEL_COLOURS):
                    for s in (-1, 1):
                        ax.axhline(s * lims[i], color=c, ls="--", lw=0.8)
            ax.plot([], [], color="k", ls="--", lw=0.8, label="limit")
        if tr.tau is not None or tr.tau_limit is not None:
            ax.legend(fontsize=6, ncol=4, loc="upper right", framealpha=0.7)
        self.cursor = ax.axvline(tr.t[0], color="k", lw=1.0)

    # ------------------------------------------------------------------ updating
    @staticmethod
    def _set(line, pts: ArrayLike) -> None:
        xyz = np.asarray(pts, dtype=float).reshape(-1, 3)
        line.set_data_3d(xyz[:, 0], xyz[:, 1], xyz[:, 2])

    def _clip_xy(self, xy: np.ndarray, cx: float, cy: float) -> np.ndarray:
        w = self.window
        out = np.column_stack([xy, np.zeros(len(xy))])
        outside = (np.abs(xy[:, 0] - cx) > w) | (np.abs(xy[:, 1] - cy) > w)
        out[outside] = np.nan
        return out

    def update(self, t: float) -> list:
        """Draw the pose at time ``t`` [s]; return the artists that changed."""
        p, prm, tr = self.traj.pose_at(t), self.params, self.traj
        cx, cy, w = p.x, p.y, self.window
        self.ax.set_xlim(cx - w, cx + w)
        self.ax.set_ylim(cy - w, cy + w)
        self.ax.set_zlim(0.0, 2.0 * w)
        self._set(self.trace_planned, self._clip_xy(self._planned_xy, cx, cy))
        done = self._planned_xy[tr.t <= t]
        self._set(self.trace_done, self._clip_xy(np.vstack([done, [[cx, cy]]]), cx, cy))
        if self._ref_xy is not None:
            self._set(self.trace_ref, self._clip_xy(self._ref_xy, cx, cy))
        self._set(self.contact, [cx, cy, 0.0])
        for ln, (pts, _, _) in zip(self.ground_lines, self._ground, strict=True):
            self._set(ln, self._clip_xy(pts[:, :2], cx, cy))
        for ln, pts in zip(
            self.meridians, scene.shell_meridians(p, prm, len(self.meridians)), strict=True
        ):
            self._set(ln, pts)
        self._set(self.band, scene.shell_parallel(p, prm, 0.0))
        for ln, lat in zip(self.band_edges, (-0.2, 0.2), strict=True):
            self._set(ln, scene.shell_parallel(p, prm, lat))
        self._set(self.pole, scene.shell_pole(p, prm))
        centres = scene.wheel_centres(p, prm)
        self.platform_face.set_verts([centres])
        self._set(self.platform_edge, scene.platform_outline(p, prm))
        self._set(self.rod, scene.platform_rod(p, prm))
        self._set(self.cog, scene.platform_cog(p, prm))
        self._set(self.wheel_centres, centres)
        for j in range(3):
            self._set(self.rims[j], scene.wheel_rim(p, prm, j))
            self._set(self.spokes[j], scene.wheel_spoke(p, prm, j))
            self._set(self.axes_lines[j], scene.wheel_axis_segment(p, prm, j))
        self.cursor.set_xdata([t, t])
        self.time_text.set_text(f"t = {t:6.2f} s   x = {p.x:+.3f} m   y = {p.y:+.3f} m")
        return [self.cursor, self.time_text]

    def close(self) -> None:
        """Release the figure's artists (the figure belongs to no pyplot registry)."""
        self.fig.clear()


@dataclass(frozen=True)
class AnimationInfo:
    """What :func:`render_animation` wrote."""

    path: Path
    n_frames: int
    fps: float
    speed: float
    wall_time_s: float

    @property
    def frames_per_second_rendered(self) -> float:
        """Rendering throughput [frames per wall-clock second]."""
        return self.n_frames / self.wall_time_s if self.wall_time_s > 0 else math.inf


class _GifWriter(animation.PillowWriter):
    """Pillow's GIF writer, each frame reduced to 256 colours as soon as it is grabbed.

    The fast octree quantizer is much faster than the median cut Pillow uses
    when it saves RGB frames (docs/benchmarks.md,
    "sphere_ocp.plots.animate._GifWriter"), and palette frames take a third of
    the memory.
    """

    _frames: list[Image.Image]  # PillowWriter's grabbed frames (set in its setup)

    def grab_frame(self, **savefig_kwargs):
        super().grab_frame(**savefig_kwargs)
        im = self._frames[-1]
        if im.mode == "RGB":
            self._frames[-1] = im.quantize(256, method=Image.Quantize.FASTOCTREE)


def _writer(path: Path, fps: float) -> animation.MovieWriter | animation.PillowWriter:
    # The writers take a fractional frame rate (``--fps 2.5``); their stubs say int.
    ext = path.suffix.lower()
    if ext == ".gif":
        return _GifWriter(fps=fps)  # type: ignore[arg-type]
    if ext == ".mp4":
        if not animation.FFMpegWriter.isAvailable():
            raise ConfigError(
                "writing MP4 needs ffmpeg, which was not found on PATH; install it "
                "(e.g. 'apt-get install ffmpeg' or 'conda install ffmpeg') or write a .gif"
            )
        return animation.FFMpegWriter(
            fps=fps,  # type: ignore[arg-type]
            codec="libx264",
            extra_args=["-pix_fmt", "yuv420p"],
        )
    raise ConfigError(
        f"unknown animation format '{ext or path.name}': expected .gif or .mp4", file=str(path)
    )


def render_animation(
    traj: Trajectory,
    params: RobotParams,
    out_path: str | Path,
    *,
    fps: float = 20.0,
    speed: float = 1.0,
    dpi: float = 100.0,
    figsize: tuple[float, float] = (6.4, 7.2),
    progress: ProgressCallback | None = None,
    max_frames: int | None = None,
    annotations: Annotations | None = None,
) -> AnimationInfo:
    """Render ``traj`` to a GIF (Pillow) or an MP4 (ffmpeg) at ``out_path``.

    Parameters
    ----------
    traj : Trajectory
    params : RobotParams
    out_path : path
        ``.gif`` or ``.mp4``.
    fps : float
        Frames per second of the video.
    speed : float
        Simulated seconds per video second (1 = real time).
    dpi, figsize
        Frame size in pixels is ``figsize * dpi``.
    progress : callable, optional
        Called as ``progress(k, n)`` after each frame.
    max_frames : int, optional
        Stop after this many frames (for previews).
    annotations : Annotations, optional
        Keep-out zones and via-points drawn on the ground
        (:mod:`sphere_ocp.plots.annotations`).

    Returns
    -------
    AnimationInfo

    Raises
    ------
    ConfigError
        On an unknown extension, MP4 without ffmpeg, or non-positive fps/speed.
    """
    path = Path(out_path)
    times = frame_times(float(traj.t[0]), traj.duration, fps, speed)
    if max_frames is not None:
        times = times[: max(1, int(max_frames))]
    writer = _writer(path, fps)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(times)
    t_start = time.perf_counter()
    sc = RobotScene(traj, params, figsize=figsize, dpi=dpi, annotations=annotations)
    try:
        with writer.saving(sc.fig, str(path), dpi=dpi):
            for k, t in enumerate(times):
                sc.update(float(t))
                writer.grab_frame()
                if progress is not None:
                    progress(k + 1, n)
    finally:
        sc.close()
    wall = time.perf_counter() - t_start
    log.info("wrote %s: %d frames in %.2f s (%.1f frames/s)", path, n, wall, n / max(wall, 1e-9))
    return AnimationInfo(
        path=path, n_frames=n, fps=float(fps), speed=float(speed), wall_time_s=wall
    )


def render_frame(
    traj: Trajectory,
    params: RobotParams,
    t: float,
    out_path: str | Path,
    *,
    dpi: float = 100.0,
    figsize: tuple[float, float] = (6.4, 7.2),
    annotations: Annotations | None = None,
) -> Path:
    """Save the single frame at time ``t`` [s] as a PNG (for previews and reports)."""
    sc = RobotScene(traj, params, figsize=figsize, dpi=dpi, annotations=annotations)
    try:
        sc.update(float(t))
        sc.fig.savefig(out_path, dpi=dpi)
    finally:
        sc.close()
    return Path(out_path)
