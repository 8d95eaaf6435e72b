"""Offscreen rendering of cell runs: recorded poses, the deformed cups, cameras, stills.

A :class:`MotionRecorder` is passed to :func:`gompst.cell.simulate.simulate` as its step
observer; it copies, at a fixed period of simulated time, the MuJoCo positions, the tool pose
and the suction state (lip contact points, cup pressures). It only reads, so a run with a
recorder is the same run as without (``tests/cell/test_render.py`` checks it).

Drawing. The cell's cup cylinders are rigid; the drawing replaces them with one cylinder per
cup from its base on the plate to its lip, the lip following the suction model's contact point,
so lip compression and shear show. They are sub-millimetre to ~1.5 mm, so the lip deflection
is drawn ``exaggeration`` times its size: the block is drawn moved by ``(exaggeration − 1)``
times the mean lip deflection of the cups still on its face (weighted by their share, so the
extra offset fades as cups let go) and each lip ends on the block as drawn; a lip counts as on
the face while compressed with its contact point within a cup radius of its rest position. A
cup's colour goes from blue (its static vacuum) to red (at atmosphere). Everything else is
drawn where the physics has it.

GL. MuJoCo's offscreen context comes from ``MUJOCO_GL``, fixed when ``mujoco`` is imported (see
:mod:`gompst.gl`); when no context can be made, :class:`GLUnavailable` says so and names
the setting.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from gompst.cell.scene import FLOOR_GEOM, CellScene
from gompst.cell.suction import SuctionState
from gompst.gl import GL_ENV, INSTALL_HINT

HIDDEN_GROUP = 5  # geom group of the rigid cup cylinders in the render copy (not drawn)
FLOOR_DROP_M = 0.01  # the floor is drawn this far below z = 0 so it does not z-fight a table top
VACUUM_RGBA = np.array([0.15, 0.35, 0.95, 1.0], dtype=np.float32)
VENTED_RGBA = np.array([0.95, 0.15, 0.1, 1.0], dtype=np.float32)
# A self-lit plane behind the cell, facing the camera, stands in for a sky (a compiled model
# cannot get a skybox; MuJoCo's clear colour is black).
BACKDROP_DISTANCE_M = 10.0
BACKDROP_RGBA = np.array([0.93, 0.95, 0.98, 1.0], dtype=np.float32)


class GLUnavailable(RuntimeError):
    """No OpenGL context for offscreen rendering; the message names ``MUJOCO_GL``."""


@dataclass(frozen=True)
class RecordedMotion:
    """Poses and suction state at the recorded instants (F frames). Times on the run clock (s,
    settling included); world frame, m; pressures absolute, Pa."""

    t_s: np.ndarray  # (F,)
    qpos: np.ndarray  # (F, nq)
    tool_pos: np.ndarray  # (F, 3)
    tool_rot: np.ndarray  # (F, 3, 3)
    contact_w: np.ndarray  # (F, 4, 3) lip contact points on the block face
    touching: np.ndarray  # (F, 4) bool: lip on the face (compression > 0)
    p_cup: np.ndarray  # (F, 4)
    p_manifold: np.ndarray  # (F,)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def index_at(self, t_s: float) -> int:
        """The last frame recorded at or before ``t_s`` (the first one before the start)."""
        return max(int(np.searchsorted(self.t_s, t_s + 1e-9, side="right")) - 1, 0)


class MotionRecorder:
    """Step observer for :func:`simulate` that records a frame every ``period_s`` of simulated
    time (the first physics step at or after each multiple of ``period_s``)."""

    def __init__(self, scene: CellScene, period_s: float) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"recording period must be > 0 s, got {period_s}")
        self.scene = scene
        self.period_s = float(period_s)
        self._next = 0.0
        self._frames: list[tuple] = []

    def __call__(self, t: float, data: mujoco.MjData, state: SuctionState) -> None:
        if t + 1e-9 < self._next:
            return
        sc = self.scene
        b = sc.block_body
        block_rot = data.xmat[b].reshape(3, 3)
        contact = data.xpos[b] + state.contact_block @ block_rot.T
        g = sc.gripper_body
        self._frames.append(
            (
                t,
                data.qpos.copy(),
                data.xpos[g].copy(),
                data.xmat[g].reshape(3, 3).copy(),
                contact,
                state.compression > 0.0,
                state.p_cup.copy(),
                state.p_manifold,
            )
        )
        self._next = (math.floor(t / self.period_s + 1e-9) + 1) * self.period_s

    def motion(self) -> RecordedMotion:
        if not self._frames:
            raise ValueError("nothing recorded: the recorder was not passed to a run")
        cols = list(zip(*self._frames, strict=True))
        return RecordedMotion(
            t_s=np.asarray(cols[0], dtype=float),
            qpos=np.stack(cols[1]),
            tool_pos=np.stack(cols[2]),
            tool_rot=np.stack(cols[3]),
            contact_w=np.stack(cols[4]),
            touching=np.stack(cols[5]),
            p_cup=np.stack(cols[6]),
            p_manifold=np.asarray(cols[7], dtype=float),
        )


@dataclass(frozen=True)
class CupDrawing:
    """The four cups as drawn: cylinder from ``base`` to ``lip`` (world, m) and the share of the
    static vacuum each keeps (``vacuum``, 0 vented … 1)."""

    base: np.ndarray  # (4, 3)
    lip: np.ndarray  # (4, 3)
    vacuum: np.ndarray  # (4,)


@dataclass(frozen=True)
class DrawnPose:
    """What one frame draws: positions for the render model and the cups."""

    qpos: np.ndarray
    cups: CupDrawing


def drawn_pose(
    scene: CellScene,
    motion: RecordedMotion,
    k: int,
    exaggeration: float,
    p_atm_pa: float,
    p_cup_static_pa: float,
    cup_height_m: float,
) -> DrawnPose:
    """Frame ``k`` of ``motion`` with the lip deflection drawn ``exaggeration`` times (module
    docstring). ``p_cup_static_pa``: the static-hold cup pressure (``RunRecord.extras``)."""
    if exaggeration < 1.0:
        raise ValueError(f"exaggeration must be >= 1, got {exaggeration}")
    rot, pos = motion.tool_rot[k], motion.tool_pos[k]
    anchors = scene.cup_positions_tool  # (4, 3) undeformed lip centres, tool frame
    contact = motion.contact_w[k]
    deflection = (contact - pos) @ rot - anchors  # (4, 3) tool frame
    # drawn on the face: compressed, and its contact point within a cup radius of the anchor
    # (after a drop the block's material points can come back to the lip plane far away)
    radius = float(scene.model.geom_size[cup_geom_ids(scene)[0], 0])
    touching = motion.touching[k] & (np.linalg.norm(deflection[:, :2], axis=1) <= radius)
    share = touching.mean()
    extra_tool = np.zeros(3)
    if share > 0:
        extra_tool = (exaggeration - 1.0) * deflection[touching].mean(axis=0) * share
    extra_w = rot @ extra_tool
    qpos = motion.qpos[k].copy()
    bq = scene.block_qpos
    qpos[bq : bq + 3] += extra_w
    base = pos + (anchors - np.array([0.0, 0.0, cup_height_m])) @ rot.T
    rest = pos + anchors @ rot.T
    lip = np.where(touching[:, None], contact + extra_w, rest)
    span = max(p_atm_pa - p_cup_static_pa, 1.0)
    vacuum = np.clip((p_atm_pa - motion.p_cup[k]) / span, 0.0, 1.0)
    return DrawnPose(qpos, CupDrawing(base, lip, vacuum))


@dataclass(frozen=True)
class CameraView:
    """A free camera: looks at ``lookat`` (m) from ``distance`` m, ``azimuth_deg`` and
    ``elevation_deg`` as in MuJoCo (forward = (cos e cos a, cos e sin a, sin e))."""

    lookat: tuple[float, float, float]
    distance: float
    azimuth_deg: float
    elevation_deg: float

    def mjv(self) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat
        cam.distance = self.distance
        cam.azimuth = self.azimuth_deg
        cam.elevation = self.elevation_deg
        return cam


def fit_camera(
    points: np.ndarray,
    robot_base: np.ndarray,
    aspect: float,
    fovy_deg: float = 45.0,
    elevation_deg: float = -20.0,
    margin: float = 1.25,
) -> CameraView:
    """A fixed camera that shows all ``points`` (P, 3) (the tool and block path): it looks
    across the main horizontal direction of the path, from the side of the path away from
    ``robot_base``, and backs off until the points' extent fits the view ``aspect`` (w/h)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 1:
        raise ValueError(f"camera points must be (P, 3), got {pts.shape}")
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    xy = pts[:, :2] - pts[:, :2].mean(axis=0)
    if len(pts) > 1 and np.ptp(xy, axis=0).max() > 1e-6:
        _, _, vt = np.linalg.svd(xy, full_matrices=False)
        along = vt[0]
    else:
        along = np.array([0.0, 1.0])
    across = np.array([-along[1], along[0]])
    away = centre[:2] - np.asarray(robot_base, dtype=float)[:2]
    if across @ away < 0:  # camera on the far side from the robot: forward points towards it
        across = -across
    forward_xy = -across
    width = float(np.ptp(pts[:, :2] @ along)) if len(pts) > 1 else 0.0
    depth = float(np.ptp(pts[:, :2] @ across)) if len(pts) > 1 else 0.0
    height = float(np.ptp(pts[:, 2])) if len(pts) > 1 else 0.0
    tan_half = math.tan(math.radians(fovy_deg) / 2.0)
    el = math.radians(elevation_deg)
    vertical = height * math.cos(el) + depth * abs(math.sin(el))
    need = max(0.5 * width / (tan_half * aspect), 0.5 * vertical / tan_half, 0.3)
    return CameraView(
        lookat=tuple(float(c) for c in centre),
        distance=margin * need + 0.5 * depth,
        azimuth_deg=math.degrees(math.atan2(forward_xy[1], forward_xy[0])),
        elevation_deg=elevation_deg,
    )


def closeup_camera(
    lookat: np.ndarray,
    azimuth_deg: float,
    distance_m: float = 0.3,
    elevation_deg: float = -12.0,
) -> mujoco.MjvCamera:
    """A close camera on ``lookat`` (m, world; the gripper's lip plane, moved every frame)."""
    return CameraView(tuple(float(c) for c in lookat), distance_m, azimuth_deg, elevation_deg).mjv()


def render_model(scene: CellScene, width: int, height: int) -> mujoco.MjModel:
    """A copy of the scene's model for drawing: offscreen buffer of ``width`` × ``height``,
    rigid cups hidden (drawn deformed instead), a
    brighter headlight, a lighter floor and table. The simulation's model is not touched."""
    model = copy.deepcopy(scene.model)
    model.vis.global_.offwidth = max(int(width), int(model.vis.global_.offwidth))
    model.vis.global_.offheight = max(int(height), int(model.vis.global_.offheight))
    model.vis.headlight.ambient[:] = 0.35
    model.vis.headlight.diffuse[:] = 0.55
    model.vis.headlight.specular[:] = 0.15
    for g in cup_geom_ids(scene):
        model.geom_group[g] = HIDDEN_GROUP
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
    if floor >= 0:
        model.geom_rgba[floor] = (0.82, 0.82, 0.8, 1.0)
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle:table")
    if table >= 0:  # the table apart from the obstacles standing on it
        model.geom_rgba[table] = (0.72, 0.62, 0.5, 1.0)
    return model


def cup_geom_ids(scene: CellScene) -> list[int]:
    ids = []
    for i in range(4):
        g = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, f"cup_{i}")
        if g < 0:
            raise ValueError(f"scene has no geom 'cup_{i}'")
        ids.append(g)
    return ids


def _make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    backend = os.environ.get(GL_ENV, "")
    context = getattr(mujoco, "GLContext", None)
    if context is None:
        raise GLUnavailable(
            f"offscreen rendering is disabled ({GL_ENV}={backend!r}); {INSTALL_HINT}"
        )
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # any backend failure (ImportError, GL errors, FatalError)
        shown = backend or "unset (GLFW, needs a display)"
        raise GLUnavailable(
            f"no OpenGL context for offscreen rendering with {GL_ENV}={shown}: "
            f"{type(exc).__name__}: {exc}; {INSTALL_HINT}"
        ) from exc


class SceneRenderer:
    """Draws a :class:`CellScene` at given poses into ``width`` × ``height`` RGB images.

    Owns GL contexts: use as a context manager (or call :meth:`close`). Raises
    :class:`GLUnavailable` when no offscreen context can be made.
    """

    def __init__(self, scene: CellScene, width: int, height: int) -> None:
        if width < 16 or height < 16:
            raise ValueError(f"image size must be at least 16 x 16, got {width} x {height}")
        self.scene = scene
        self.width, self.height = int(width), int(height)
        self.model = render_model(scene, width, height)
        self.data = mujoco.MjData(self.model)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[HIDDEN_GROUP] = 0
        self._cups = cup_geom_ids(scene)
        self._floor = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
        self._renderer = _make_renderer(self.model, self.width, self.height)
        self.cup_radius_m = float(scene.model.geom_size[self._cups[0], 0])

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def fovy_deg(self) -> float:
        return float(self.model.vis.global_.fovy)

    def _update(self, pose: DrawnPose, camera: mujoco.MjvCamera) -> None:
        self.data.qpos[:] = pose.qpos
        mujoco.mj_kinematics(self.model, self.data)
        if self._floor >= 0:  # drawn lower than simulated (world geoms' poses are not recomputed)
            self.data.geom_xpos[self._floor, 2] = -FLOOR_DROP_M
        self._renderer.update_scene(self.data, camera, self.option)
        scn = self._renderer.scene
        if scn.ngeom < scn.maxgeom:
            eye = scn.camera[0]
            forward = np.asarray(eye.forward, dtype=float)
            up = np.asarray(eye.up, dtype=float)
            rot = np.column_stack((np.cross(up, -forward), up, -forward))  # plane z -> camera
            sky = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(
                sky, mujoco.mjtGeom.mjGEOM_PLANE, np.array([50.0, 50.0, 1.0]),
                np.asarray(eye.pos, dtype=float) + BACKDROP_DISTANCE_M * forward,
                rot.ravel(), BACKDROP_RGBA,
            )  # fmt: skip
            sky.emission = 1.0
            sky.segid = -1  # not an object: background in segmentation
            scn.ngeom += 1
        cups = pose.cups
        for i in range(4):
            if scn.ngeom >= scn.maxgeom:
                break
            geom = scn.geoms[scn.ngeom]
            w = float(cups.vacuum[i])
            rgba = (w * VACUUM_RGBA + (1.0 - w) * VENTED_RGBA).astype(np.float32)
            mujoco.mjv_initGeom(
                geom, mujoco.mjtGeom.mjGEOM_CYLINDER, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                rgba,
            )  # fmt: skip
            mujoco.mjv_connector(
                geom, mujoco.mjtGeom.mjGEOM_CYLINDER, self.cup_radius_m, cups.base[i], cups.lip[i]
            )
            # segmentation: the drawn cup stands for the hidden cup geom
            geom.objtype = mujoco.mjtObj.mjOBJ_GEOM
            geom.objid = self._cups[i]
            geom.segid = scn.ngeom
            scn.ngeom += 1

    def render(self, pose: DrawnPose, camera: mujoco.MjvCamera) -> np.ndarray:
        """(height, width, 3) uint8 image of ``pose`` seen by ``camera``."""
        self._update(pose, camera)
        return self._renderer.render()

    def carried_mask(self, pose: DrawnPose, camera: mujoco.MjvCamera) -> np.ndarray:
        """(height, width) bool: pixels showing the gripper, its cups or the block."""
        self._update(pose, camera)
        self._renderer.enable_segmentation_rendering()
        try:
            seg = self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()
        bodies = self.model.geom_bodyid
        carried = np.zeros(self.model.ngeom + 1, dtype=bool)
        for g in range(self.model.ngeom):
            carried[g] = bodies[g] in (self.scene.gripper_body, self.scene.block_body)
        is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        ids = np.where(is_geom, seg[..., 0], self.model.ngeom)
        return carried[ids]


def _outline(mask: np.ndarray, width: int = 2) -> np.ndarray:
    """Pixels within ``width`` of the mask's border, outside the mask."""
    grown = mask.copy()
    for _ in range(width):
        g = grown.copy()
        g[1:] |= grown[:-1]
        g[:-1] |= grown[1:]
        g[:, 1:] |= grown[:, :-1]
        g[:, :-1] |= grown[:, 1:]
        grown = g
    return grown & ~mask


def multi_exposure(
    renderer: SceneRenderer,
    poses: Sequence[DrawnPose],
    camera: mujoco.MjvCamera,
    highlight: int | None = None,
    background: int | None = None,
    ghost_alpha: float = 0.55,
    highlight_rgb: tuple[int, int, int] = (230, 30, 30),
) -> np.ndarray:
    """Fig. 1-style still: the gripper, cups and block at every pose over one image.

    The whole scene is drawn at ``poses[background]`` (default: the highlighted pose, else the
    last); the carried parts of every pose are laid over it in time order, blended with
    ``ghost_alpha``, the highlighted one (the separation) opaque, tinted and outlined in
    ``highlight_rgb``. Returns (height, width, 3) uint8.
    """
    if not poses:
        raise ValueError("multi_exposure needs at least one pose")
    if highlight is not None and not 0 <= highlight < len(poses):
        raise ValueError(f"highlight index {highlight} outside 0..{len(poses) - 1}")
    if background is None:
        background = highlight if highlight is not None else len(poses) - 1
    image = renderer.render(poses[background], camera).astype(float)
    colour = np.asarray(highlight_rgb, dtype=float)
    for i, pose in enumerate(poses):
        rgb = renderer.render(pose, camera).astype(float)
        mask = renderer.carried_mask(pose, camera)
        if i == highlight:
            image[mask] = 0.6 * rgb[mask] + 0.4 * colour
            image[_outline(mask)] = colour
        else:
            image[mask] = ghost_alpha * rgb[mask] + (1.0 - ghost_alpha) * image[mask]
    return np.clip(image, 0, 255).astype(np.uint8)
