"""Videos and multi-exposure stills of cell runs (``gompst execute/lift --video``, the media stage).

A run is recorded once (:func:`record_trial`, :func:`record_lift`: the ordinary cell run with a
:class:`~gompst.cell.render.MotionRecorder` observing it) into :class:`Footage`: the poses at the
video's frame instants, the manifold pressure *as the sensor read it*, the true separation and,
when a learned model is given, its g_θ along the commanded motion. :func:`render_video` draws
one or more footages side by side on one clock: per panel the cell from a fixed camera that
shows the whole motion (plus a close-up of the gripper, inset), and under it a synchronised
plot of the pressure reading and g_θ with a cursor and a red marker at the true separation.
Time runs ``slow_motion`` times slower than real time (1 = real time); the lip deflection is
drawn ``exaggeration`` times its size (:mod:`gompst.cell.render`). The mp4 is H.264 (yuv420p)
through imageio's ffmpeg plugin (the ``media`` extra; imageio-ffmpeg ships the encoder).

Clock: times in the panels are seconds from the motion start (the settling before it is
negative), like ``t_fail_s`` of :class:`~gompst.cell.executor.TrialResult`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gompst.cell.render import (
    CameraView,
    DrawnPose,
    RecordedMotion,
    SceneRenderer,
    closeup_camera,
    drawn_pose,
    fit_camera,
    multi_exposure,
)
from gompst.cell.scene import CellScene

PANEL_DPI = 100
GAP_PX = 4  # white gap between side-by-side panels
SEPARATED_RGB = np.array([220, 30, 30], dtype=np.uint8)


class MediaInputError(ValueError):
    """Invalid video settings or inputs; the message names the field."""


@dataclass(frozen=True)
class VideoSettings:
    """How to draw. Sizes in pixels, even (H.264 yuv420p); ``fps`` of the file; ``slow_motion``
    ≥ 1 slows time (1: real time); ``exaggeration`` ≥ 1 scales the drawn lip deflection;
    ``lead_s`` of settling shown before the motion starts; ``closeup`` adds the gripper inset;
    ``crf`` is x264's constant rate factor (higher: smaller file)."""

    width: int = 480
    height: int = 360
    panel_height: int = 220
    fps: float = 30.0
    slow_motion: float = 2.0
    exaggeration: float = 5.0
    lead_s: float = 0.1
    closeup: bool = True
    crf: int = 26

    def validate(self) -> None:
        for name in ("width", "height", "panel_height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 64 or value % 2:
                raise MediaInputError(
                    f"video '{name}' must be an even integer >= 64, got {value!r}"
                )
        for name, low in (("fps", 1.0), ("slow_motion", 1.0), ("exaggeration", 1.0)):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= low):
                raise MediaInputError(f"video '{name}' must be a number >= {low}, got {value!r}")
        if not (math.isfinite(self.lead_s) and 0.0 <= self.lead_s <= 5.0):
            raise MediaInputError(f"video 'lead_s' must be in [0, 5] s, got {self.lead_s}")
        if not (isinstance(self.crf, int) and 0 <= self.crf <= 51):
            raise MediaInputError(f"video 'crf' must be an integer in [0, 51], got {self.crf!r}")

    @property
    def sim_period_s(self) -> float:
        """Simulated time between two video frames."""
        return 1.0 / (self.fps * self.slow_motion)

    @classmethod
    def from_config(cls, cfg: Any) -> VideoSettings:
        """From a mapping with (a subset of) the field names; unknown keys are an error."""
        known = set(cls.__dataclass_fields__)
        data = dict(cfg)
        unknown = sorted(set(data) - known)
        if unknown:
            raise MediaInputError(f"unknown video setting(s) {unknown}; known: {sorted(known)}")
        settings = cls(**data)
        settings.validate()
        return settings


@dataclass(frozen=True)
class Trace:
    """A time series for the panel: ``t_s`` (N,) s from the motion start, ``values`` (N,)."""

    t_s: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class Footage:
    """One recorded run, ready to draw.

    ``motion`` on the run clock; ``motion_start_s`` its motion start. From the motion start:
    ``t_fail_s`` the true separation (None: held), ``end_s`` the last simulated instant,
    ``motion_end_s`` the end of the commanded motion. ``pressure_kpa``: the sensor's readings
    (absolute kPa); ``g_theta``: the learned model along the commanded motion (or None) with
    ``d_safe`` its threshold (or None).
    """

    label: str
    outcome: str
    scene: CellScene
    motion: RecordedMotion
    motion_start_s: float
    t_fail_s: float | None
    end_s: float
    motion_end_s: float
    pressure_kpa: Trace
    p_atm_pa: float
    p_cup_static_pa: float
    cup_height_m: float
    g_theta: Trace | None = None
    d_safe: float | None = None

    def pose_at(self, t_rel_s: float, exaggeration: float) -> DrawnPose:
        k = self.motion.index_at(self.motion_start_s + t_rel_s)
        return drawn_pose(
            self.scene,
            self.motion,
            k,
            exaggeration,
            self.p_atm_pa,
            self.p_cup_static_pa,
            self.cup_height_m,
        )

    def gripper_at(self, t_rel_s: float) -> np.ndarray:
        """(3,) world position of the gripper's lip plane centre at ``t_rel_s``."""
        return self.motion.tool_pos[self.motion.index_at(self.motion_start_s + t_rel_s)]

    def carried_points(self) -> np.ndarray:
        """Tool and block positions while the block is carried (P, 3), for the camera."""
        bq = self.scene.block_qpos
        t_rel = self.motion.t_s - self.motion_start_s
        carried = np.ones(len(t_rel), dtype=bool)
        if self.t_fail_s is not None:
            carried = t_rel <= self.t_fail_s + 0.1
        return np.concatenate(
            (self.motion.tool_pos, self.motion.qpos[carried, bq : bq + 3]), axis=0
        )


def footage_from_record(
    label: str,
    outcome: str,
    scene: CellScene,
    motion: RecordedMotion,
    record: Any,
    p_atm_pa: float,
    cup_height_m: float,
    g_theta: Trace | None = None,
    d_safe: float | None = None,
) -> Footage:
    """A :class:`Footage` from a run's :class:`~gompst.cell.simulate.RunRecord` and recording."""
    t0 = float(record.motion_start_s)
    t_sep = record.t_separation_s
    return Footage(
        label=label,
        outcome=outcome,
        scene=scene,
        motion=motion,
        motion_start_s=t0,
        t_fail_s=None if t_sep is None else float(t_sep) - t0,
        end_s=float(record.truth_t[-1]) - t0,
        motion_end_s=float(record.motion_end_s) - t0,
        pressure_kpa=Trace(record.pressure_t - t0, record.pressure_pa / 1e3),
        p_atm_pa=p_atm_pa,
        p_cup_static_pa=float(record.extras["p_cup_static_pa"]),
        cup_height_m=cup_height_m,
        g_theta=g_theta,
        d_safe=d_safe,
    )


def record_trial(
    executor: Any,
    traj: Any,
    mass_kg: float,
    trial: int,
    seed: int,
    settings: VideoSettings,
    label: str,
    g_theta: Trace | None = None,
    d_safe: float | None = None,
) -> tuple[Any, Footage]:
    """Run trial ``trial`` of ``traj`` like :meth:`Executor.run_trial` (full hold, so a drop is
    seen to the end) with a recorder; returns (its TrialResult, the footage)."""
    from gompst.cell.render import MotionRecorder

    scene = executor.scene(mass_kg)
    recorder = MotionRecorder(scene, settings.sim_period_s)
    result, record = executor.run_trial(
        traj, mass_kg, trial, seed, keep_record=True, observer=recorder
    )
    outcome = result.outcome.value
    if result.t_fail_s is not None:
        outcome = f"{outcome}: grasp lost at {result.t_fail_s:.3f} s"
    footage = footage_from_record(
        label,
        outcome,
        scene,
        recorder.motion(),
        record,
        executor.cell.p_atm_kpa * 1e3,
        executor.robot.gripper.cup_height_m,
        g_theta,
        d_safe,
    )
    return result, footage


def record_lift(runner: Any, request: Any, settings: VideoSettings) -> tuple[Any, Footage]:
    """Run one lift (as :meth:`LiftRunner.run`, nothing logged) with a recorder."""
    from gompst.cell.render import MotionRecorder

    scene = runner.scene(request.mass_kg)
    recorder = MotionRecorder(scene, settings.sim_period_s)
    result = runner.run(request, None, keep_record=True, observer=recorder)
    record = result.record
    t0 = record.motion_start_s
    outcome = "held"
    if result.failed:
        outcome = f"dropped: grasp lost at {result.t_fail_s - t0:.3f} s"
    label = f"lift {request.mass_kg:g} kg at {request.grasp_angle_deg:g}°"
    footage = footage_from_record(
        label,
        outcome,
        scene,
        recorder.motion(),
        record,
        runner.cell.p_atm_kpa * 1e3,
        runner.robot.gripper.cup_height_m,
    )
    return result, footage


def frame_times(footages: Sequence[Footage], settings: VideoSettings) -> np.ndarray:
    """Video frame instants (s from the motion start), shared by all panels: from ``-lead_s``
    to the latest end, one every ``sim_period_s``."""
    if not footages:
        raise MediaInputError("nothing to render: no footage")
    end = max(f.end_s for f in footages)
    n = math.floor((end + settings.lead_s) / settings.sim_period_s + 1e-9) + 1
    return -settings.lead_s + settings.sim_period_s * np.arange(n)


class TracePanel:
    """The synchronised plot under a view: sensor pressure, g_θ, cursor, separation marker.

    Matplotlib (Agg, no pyplot) with blitting: the static plot is drawn once, each
    :meth:`draw` restores it and draws the cursor, the trace so far and the clock text.
    """

    def __init__(
        self, footage: Footage, t_range: tuple[float, float], settings: VideoSettings
    ) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.footage = footage
        self.settings = settings
        w, h = settings.width, settings.panel_height
        fig = Figure(figsize=(w / PANEL_DPI, h / PANEL_DPI), dpi=PANEL_DPI)
        self.canvas = FigureCanvasAgg(fig)
        self.figure = fig
        has_g = footage.g_theta is not None
        top = 1.0 - 40.0 / h
        grid = fig.add_gridspec(
            2 if has_g else 1, 1, left=0.13, right=0.97, top=top, bottom=0.16, hspace=0.12
        )
        ax_p = fig.add_subplot(grid[0])
        axes = [ax_p]
        p = footage.pressure_kpa
        ax_p.plot(p.t_s, p.values, color="0.8", lw=1.0)
        (self._p_line,) = ax_p.plot([], [], color="tab:blue", lw=1.2, animated=True)
        ax_p.set_ylabel("sensor\nkPa abs", fontsize=7)
        self._g_line = None
        if has_g:
            ax_g = fig.add_subplot(grid[1], sharex=ax_p)
            g = footage.g_theta
            ax_g.plot(g.t_s, g.values, color="0.8", lw=1.0)
            (self._g_line,) = ax_g.plot([], [], color="tab:purple", lw=1.2, animated=True)
            if footage.d_safe is not None:
                ax_g.axhline(footage.d_safe, color="k", ls="--", lw=0.8)
            ax_g.set_ylim(-0.03, 1.03)
            ax_g.set_ylabel("learned\n$g_\\theta$", fontsize=7)
            axes.append(ax_g)
            ax_p.tick_params(labelbottom=False)
        axes[-1].set_xlabel("time from motion start [s]", fontsize=7)
        self.markers = []
        for ax in axes:
            ax.set_xlim(*t_range)
            ax.tick_params(labelsize=6)
            ax.grid(alpha=0.3)
            if footage.t_fail_s is not None:
                self.markers.append(ax.axvline(footage.t_fail_s, color="red", lw=1.5))
        self._cursors = [ax.axvline(t_range[0], color="k", lw=1.0, animated=True) for ax in axes]
        fig.text(0.01, 1.0 - 4.0 / h, footage.label, fontsize=9, weight="bold", va="top")
        fig.text(0.99, 1.0 - 4.0 / h, footage.outcome, fontsize=8, ha="right", va="top")
        self._clock = fig.text(0.01, 1.0 - 22.0 / h, "", fontsize=8, va="top", animated=True)
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(fig.bbox)

    @property
    def separation_marker_s(self) -> float | None:
        """Where the red separation marker is drawn (s from the motion start), or None."""
        if not self.markers:
            return None
        return float(np.asarray(self.markers[0].get_xdata(), dtype=float)[0])

    def draw(self, t_s: float) -> np.ndarray:
        """(panel_height, width, 3) uint8 at time ``t_s`` from the motion start."""
        self.canvas.restore_region(self._background)
        p = self.footage.pressure_kpa
        k = int(np.searchsorted(p.t_s, t_s, side="right"))
        self._p_line.set_data(p.t_s[:k], p.values[:k])
        artists = [self._p_line]
        if self._g_line is not None:
            g = self.footage.g_theta
            j = int(np.searchsorted(g.t_s, t_s, side="right"))
            self._g_line.set_data(g.t_s[:j], g.values[:j])
            artists.append(self._g_line)
        for cursor in self._cursors:
            cursor.set_xdata([t_s, t_s])
            artists.append(cursor)
        s = self.settings
        state = ""
        if self.footage.t_fail_s is not None and t_s >= self.footage.t_fail_s:
            state = "   SEPARATED"
        speed = "real time" if s.slow_motion == 1 else f"×{s.slow_motion:g} slow motion"
        self._clock.set_text(
            f"t = {t_s:+.3f} s   {speed}   lip deflection ×{s.exaggeration:g}{state}"
        )
        self._clock.set_color("red" if state else "black")
        for artist in artists:
            artist.axes.draw_artist(artist)
        self.figure.draw_artist(self._clock)
        rgba = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])


class PanelRenderer:
    """Draws one footage's panel (view, inset, plot) at any time of the shared clock."""

    def __init__(
        self,
        footage: Footage,
        camera: CameraView,
        t_range: tuple[float, float],
        settings: VideoSettings,
    ) -> None:
        self.footage = footage
        self.settings = settings
        self.camera = camera.mjv()
        self.view = SceneRenderer(footage.scene, settings.width, settings.height)
        self.inset = None
        if settings.closeup:
            w = 2 * (settings.width // 6)
            h = 2 * (settings.height // 6)
            self.inset = SceneRenderer(footage.scene, max(w, 16), max(h, 16))
        self.azimuth_deg = camera.azimuth_deg
        self.panel = TracePanel(footage, t_range, settings)

    def close(self) -> None:
        self.view.close()
        if self.inset is not None:
            self.inset.close()

    def draw(self, t_s: float) -> np.ndarray:
        """(height + panel_height, width, 3) uint8."""
        s = self.settings
        f = self.footage
        t_shown = min(t_s, f.end_s)
        pose = f.pose_at(t_shown, s.exaggeration)
        image = self.view.render(pose, self.camera)
        if self.inset is not None:
            small = self.inset.render(pose, closeup_camera(f.gripper_at(t_shown), self.azimuth_deg))
            h, w = small.shape[:2]
            image[4 : 8 + h, -(8 + w) : -4] = 255
            image[6 : 6 + h, -(6 + w) : -6] = small
        if f.t_fail_s is not None and t_shown >= f.t_fail_s:
            image[:4], image[-4:], image[:, :4], image[:, -4:] = (SEPARATED_RGB,) * 4
        return np.concatenate((image, self.panel.draw(t_s)), axis=0)


def shared_camera(footages: Sequence[Footage], settings: VideoSettings) -> CameraView:
    """One fixed camera that shows every footage's carried block and tool path."""
    points = np.concatenate([f.carried_points() for f in footages], axis=0)
    return fit_camera(points, np.zeros(3), settings.width / settings.height)


@dataclass(frozen=True)
class VideoInfo:
    """A written video: ``frames`` at ``fps``; ``width`` × ``height`` pixels; simulated time
    ``sim_duration_s`` shown ``slow_motion`` times slower."""

    path: Path
    frames: int
    fps: float
    width: int
    height: int
    slow_motion: float
    sim_duration_s: float
    bytes: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "frames": self.frames,
            "fps": self.fps,
            "width": self.width,
            "height": self.height,
            "slow_motion": self.slow_motion,
            "sim_duration_s": round(self.sim_duration_s, 4),
            "bytes": self.bytes,
        }


def video_frames(
    footages: Sequence[Footage], settings: VideoSettings, camera: CameraView | None = None
) -> Iterator[np.ndarray]:
    """The frames of :func:`render_video` (one image: the panels side by side). The renderers
    are made here, before the first frame (so a missing GL backend fails at once); they are
    released when the frames are exhausted or the iterator is closed."""
    settings.validate()
    times = frame_times(footages, settings)
    camera = camera or shared_camera(footages, settings)
    t_range = (float(times[0]), float(times[-1]))
    panels: list[PanelRenderer] = []
    try:
        for f in footages:
            panels.append(PanelRenderer(f, camera, t_range, settings))
    except BaseException:
        for panel in panels:
            panel.close()
        raise
    return _side_by_side(panels, times)


def _side_by_side(panels: list[PanelRenderer], times: np.ndarray) -> Iterator[np.ndarray]:
    try:
        gap = None
        for t in times:
            parts = []
            for i, panel in enumerate(panels):
                image = panel.draw(float(t))
                if i:
                    if gap is None:
                        gap = np.full((image.shape[0], GAP_PX, 3), 255, dtype=np.uint8)
                    parts.append(gap)
                parts.append(image)
            yield np.concatenate(parts, axis=1)
    finally:
        for panel in panels:
            panel.close()


def write_mp4(
    frames: Iterator[np.ndarray],
    path: Path | str,
    fps: float,
    crf: int,
    total: int | None = None,
    progress: bool = True,
) -> tuple[int, tuple[int, int]]:
    """Encode ``frames`` (each (H, W, 3) uint8, H and W even) as H.264 mp4 at ``fps``, written
    atomically; returns (frame count, (H, W)). A tqdm bar shows when ``progress``."""
    import imageio.v2 as imageio
    from tqdm import tqdm

    from gompst.io import atomic_path

    path = Path(path)
    count, shape = 0, (0, 0)
    with atomic_path(path) as tmp:
        video_tmp = tmp.with_suffix(".mp4")  # ffmpeg picks the container from the suffix
        try:
            writer = imageio.get_writer(
                video_tmp,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                pixelformat="yuv420p",
                macro_block_size=2,
                ffmpeg_log_level="error",
                output_params=["-crf", str(crf), "-preset", "medium", "-movflags", "+faststart"],
            )
            with writer, tqdm(total=total, desc=f"render {path.name}", disable=not progress) as bar:
                for frame in frames:
                    if frame.ndim != 3 or frame.shape[2] != 3 or frame.shape[0] % 2:
                        raise MediaInputError(f"frame must be (H, W, 3), H, W even: {frame.shape}")
                    writer.append_data(frame)
                    count += 1
                    shape = frame.shape[:2]
                    bar.update(1)
            video_tmp.replace(tmp)
        finally:
            video_tmp.unlink(missing_ok=True)
    if count == 0:
        raise MediaInputError("no frames to write")
    return count, shape


def render_video(
    footages: Sequence[Footage],
    path: Path | str,
    settings: VideoSettings,
    camera: CameraView | None = None,
    progress: bool = True,
) -> VideoInfo:
    """Render ``footages`` side by side on one clock into the mp4 ``path``."""
    settings.validate()
    times = frame_times(footages, settings)
    frames = video_frames(footages, settings, camera)
    count, (h, w) = write_mp4(frames, path, settings.fps, settings.crf, len(times), progress)
    return VideoInfo(
        path=Path(path),
        frames=count,
        fps=float(settings.fps),
        width=w,
        height=h,
        slow_motion=float(settings.slow_motion),
        sim_duration_s=float(times[-1] - times[0]),
        bytes=Path(path).stat().st_size,
    )


def exposure_times(footage: Footage, exposures: int) -> tuple[list[float], int | None]:
    """``exposures`` evenly spaced instants over the commanded motion (start to end); when the
    block separated, the separation instant is added and its index returned."""
    if exposures < 2:
        raise MediaInputError(f"a multi-exposure still needs >= 2 exposures, got {exposures}")
    end = min(footage.motion_end_s, footage.end_s)
    times = [float(t) for t in np.linspace(0.0, end, exposures)]
    if footage.t_fail_s is None:
        return times, None
    times = sorted({*times, footage.t_fail_s})
    return times, times.index(footage.t_fail_s)


def render_still(
    footage: Footage,
    path: Path | str,
    settings: VideoSettings,
    exposures: int = 8,
    camera: CameraView | None = None,
    scale: int = 2,
) -> Path:
    """A multi-exposure PNG of ``footage`` (``scale`` × the video's view size), written
    atomically; the separation instant is highlighted."""
    import imageio.v2 as imageio

    from gompst.io import atomic_path

    settings.validate()
    camera = camera or shared_camera([footage], settings)
    times, highlight = exposure_times(footage, exposures)
    poses = [footage.pose_at(t, settings.exaggeration) for t in times]
    with SceneRenderer(footage.scene, settings.width * scale, settings.height * scale) as r:
        image = multi_exposure(r, poses, camera.mjv(), highlight=highlight)
    with atomic_path(path) as tmp:
        imageio.imwrite(tmp, image, format="PNG")
    return Path(path)
