"""Signed distances (coal) between the moving robot bodies and box obstacles, with q-gradients.

Moving bodies (each a convex coal geometry rigidly attached to a joint):

- the UR5 links ``shoulder_link`` … ``wrist_3_link``: convex hulls of example-robot-data's
  collision meshes (loaded through ``pinocchio.buildGeomFromUrdf``, hull built by coal/qhull);
- the gripper: ``gripper_adapter`` (cylinder, flange Ø63 mm, flange face → plate; measured on a
  circumscribed 24-sided prism where coal's EPA fails on a deep penetration), ``gripper_plate``
  (box, ``plate_size × plate_size × plate_thickness``) and ``gripper_cups`` (box around the four
  cups, ``(spacing + Ø) × (spacing + Ø) × cup_height``, its far face on the cup-lip plane);
- the held block (``BlockSpec``): a box whose grasped face lies on the cup-lip plane.

Obstacles are :class:`Box` es fixed in the world. For every kept (body, obstacle) pair the signed
distance ``d`` (m, negative when penetrating) comes from ``coal.distance`` and its gradient is

    ∂d/∂q = −nᵀ J_p(q)        (6,)

with ``n`` coal's unit normal from the body to the obstacle and ``J_p`` the world-aligned linear
Jacobian of the body's witness point ``p``: from pinocchio's WORLD joint Jacobian ``J`` of the
body's joint, ``J_p = J_lin − [p]× J_ang``. It is not differentiable where the closest feature
switches.

Pairs skipped, with their reason (``CollisionModel.skipped_pairs``):

- ``base_link`` × every obstacle: the base is fixed, its distance is a constant (and the base is
  mounted on the table by design); the tiny ``ee_link`` placeholder box lies inside the flange;
- any body × obstacle that the body can never reach: the obstacle's box lies farther from the
  shoulder-pan joint's origin than the body's reach (sum of the joint offsets down the chain plus
  the body's bounding-sphere radius and offset), for all q.

Broad phase: each body has a bounding sphere (centre, radius from its vertices). For a pair, the
sphere–box distance minus the radius is a lower bound of the true distance. If this bound exceeds
``broad_phase_m`` (default 0.10 m) the exact coal query is skipped and the *lower bound* is
reported, with the gradient of the bound (witness point = sphere centre). Reported values below
``broad_phase_m`` are therefore exact, larger ones are conservative lower bounds, which is all a
``d ≥ margin`` constraint with ``margin < broad_phase_m`` needs. ``broad_phase_m=inf`` makes every
query exact.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import coal
import numpy as np
import pinocchio as pin

from gompst.robot.model import BlockSpec, RobotModel

__all__ = ["FLANGE_RADIUS_M", "Box", "CollisionModel"]

LOG = logging.getLogger(__name__)

#: UR5 tool flange radius (ISO 9409-1-50-4-M6 flange, Ø63 mm).
FLANGE_RADIUS_M = 0.0315

#: |distance| (m) beyond which coal's answer is a failure marker (−DBL_MAX), not a distance
_FAILED_DISTANCE_M = 1e3

_LINK_PREFIXES = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)


@dataclass(frozen=True, eq=False)
class Box:
    """An axis-aligned-in-z box obstacle: ``center`` (3,) m in the world, full side lengths
    ``size`` (3,) m along its own x, y, z, rotated by ``yaw_rad`` about world z."""

    name: str
    center: np.ndarray
    size: np.ndarray
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Box: name must be a non-empty string, got {self.name!r}")
        center = np.array(self.center, dtype=float).reshape(-1)
        size = np.array(self.size, dtype=float).reshape(-1)
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            raise ValueError(f"Box {self.name!r}: center must be 3 finite numbers, got {center}")
        if size.shape != (3,) or not np.all(np.isfinite(size)) or not np.all(size > 0):
            raise ValueError(f"Box {self.name!r}: size must be 3 positive numbers, got {size}")
        yaw = float(self.yaw_rad)
        if not math.isfinite(yaw):
            raise ValueError(f"Box {self.name!r}: yaw_rad must be finite, got {self.yaw_rad}")
        center.flags.writeable = False
        size.flags.writeable = False
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "yaw_rad", yaw)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) world rotation of the box frame."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    @property
    def pose(self) -> pin.SE3:
        return pin.SE3(self.rotation, self.center.copy())

    @property
    def top_z(self) -> float:
        return float(self.center[2] + self.size[2] / 2.0)

    def corners(self) -> np.ndarray:
        """(8, 3) world corners."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return (self.rotation @ (signs * self.size / 2.0).T).T + self.center

    def signed_distance_to_points(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) of world points (..., 3) to the box (negative inside)."""
        local = (np.asarray(points, dtype=float) - self.center) @ self.rotation
        half = self.size / 2.0
        q = np.abs(local) - half
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(np.max(q, axis=-1), 0.0)
        return outside + inside

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Box) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash((self.name, tuple(self.center), tuple(self.size), self.yaw_rad))

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "center": [float(v) for v in self.center],
            "size": [float(v) for v in self.size],
            "yaw_rad": float(self.yaw_rad),
        }


@dataclass(frozen=True)
class _Body:
    name: str
    joint_id: int
    placement: pin.SE3  # body frame in the joint frame
    geometry: coal.CollisionGeometry
    sphere_center: np.ndarray  # (3,) in the body frame
    sphere_radius: float
    # polytope used where coal cannot measure a penetration of ``geometry`` (see ``_query``)
    polytope: coal.CollisionGeometry | None = None


def _prism_around_cylinder(radius: float, length: float, sides: int = 24) -> coal.ConvexBase:
    """Convex prism circumscribing a z-axis cylinder (radius, full length; m): coal's EPA
    fails on some deep cylinder–box penetrations (it returns −DBL_MAX), and on a polytope it
    does not. Circumscribed, so the prism's distances are never larger than the cylinder's (at
    most ``radius · (1/cos(π/sides) − 1)`` ≈ 0.3 mm smaller for the adapter)."""
    r = radius / math.cos(math.pi / sides)
    angles = 2.0 * math.pi * np.arange(sides) / sides
    points = [
        np.array([r * math.cos(a), r * math.sin(a), z])
        for z in (-length / 2.0, length / 2.0)
        for a in angles
    ]
    return coal.Convex.convexHull(points, False, "Qt")


def _sphere_of_points(points: np.ndarray) -> tuple[np.ndarray, float]:
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    return centre, float(np.max(np.linalg.norm(points - centre, axis=1)))


def _box_points(size: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return signs * np.asarray(size) / 2.0


def _robot_bodies(robot: RobotModel, block: BlockSpec | None) -> tuple[list[_Body], list[str]]:
    geom_model = robot.collision_geometry
    bodies: list[_Body] = []
    ignored: list[str] = []
    for obj in geom_model.geometryObjects:
        link = obj.name.rsplit("_", 1)[0]
        if link not in _LINK_PREFIXES:
            ignored.append(link)
            continue
        geo = obj.geometry
        if not isinstance(geo, coal.BVHModelBase):
            raise RuntimeError(f"{robot.urdf_path}: collision geometry of {link} is not a mesh")
        scale = np.asarray(obj.meshScale)
        if not np.allclose(scale, 1.0):
            raise RuntimeError(f"{robot.urdf_path}: unexpected mesh scale {scale} for {link}")
        if geo.convex is None:  # built once per robot (the geometry is the robot's, cached)
            geo.buildConvexHull(True, "Qt")
        hull = geo.convex
        points = np.asarray(hull.points()).copy()
        centre, radius = _sphere_of_points(points)
        bodies.append(
            _Body(link, int(obj.parentJoint), pin.SE3(obj.placement), hull, centre, radius)
        )

    gripper = robot.gripper
    flange = robot.model.frames[robot.flange_frame_id]
    joint = int(flange.parentJoint)
    f_place = flange.placement

    def add_box(name: str, size: np.ndarray, z_centre_in_flange: float) -> None:
        place = f_place * pin.SE3(np.eye(3), np.array([0.0, 0.0, z_centre_in_flange]))
        centre, radius = _sphere_of_points(_box_points(size))
        bodies.append(_Body(name, joint, place, coal.Box(*size), centre, radius))

    adapter_len = gripper.plate_offset_m
    place = f_place * pin.SE3(np.eye(3), np.array([0.0, 0.0, adapter_len / 2.0]))
    bodies.append(
        _Body(
            "gripper_adapter",
            joint,
            place,
            coal.Cylinder(FLANGE_RADIUS_M, adapter_len),
            np.zeros(3),
            float(math.hypot(FLANGE_RADIUS_M, adapter_len / 2.0)),
            _prism_around_cylinder(FLANGE_RADIUS_M, adapter_len),
        )
    )
    plate = np.array([gripper.plate_size_m, gripper.plate_size_m, gripper.plate_thickness_m])
    add_box("gripper_plate", plate, gripper.plate_offset_m + gripper.plate_thickness_m / 2.0)
    cup_side = gripper.cup_spacing_m + gripper.cup_diameter_m
    cups = np.array([cup_side, cup_side, gripper.cup_height_m])
    add_box(
        "gripper_cups",
        cups,
        gripper.plate_offset_m + gripper.plate_thickness_m + gripper.cup_height_m / 2.0,
    )
    if block is not None:
        size = np.asarray(block.size_m, dtype=float)
        add_box("block", size, gripper.tool_offset_m + float(block.centre_in_tool[2]))
    return bodies, ignored


def _lever_arms(robot: RobotModel, body: _Body) -> np.ndarray:
    """(nv,) upper bounds (m) on the distance from joint ``j``'s axis to any point of ``body``,
    for all q (0 for the joints after the body's): the distance from the joint's origin — the
    joint offsets down the chain from ``j`` to the body's joint plus the body's bounding sphere.
    A point of the body moves at most ``Σ_j arm_j |Δq_j|`` along the joint-space segment
    ``q → q + Δq`` (each joint turns it about an axis at most ``arm_j`` away)."""
    arms = np.zeros(robot.model.nv)
    own = float(np.linalg.norm(body.placement.act(body.sphere_center))) + body.sphere_radius
    j = body.joint_id
    chain = own
    while j >= 1:
        arms[j - 1] = chain  # joint index j ↔ velocity column j - 1 (revolute joints)
        chain += float(np.linalg.norm(robot.model.jointPlacements[j].translation))
        j = robot.model.parents[j]
    return arms


def _reach_bound(robot: RobotModel, body: _Body) -> float:
    """Upper bound (m) on the distance from the shoulder-pan joint origin to any body point."""
    total = 0.0
    j = body.joint_id
    while j > 1:
        total += float(np.linalg.norm(robot.model.jointPlacements[j].translation))
        j = robot.model.parents[j]
    total += float(np.linalg.norm(body.placement.act(body.sphere_center))) + body.sphere_radius
    return total


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """Distance queries for a fixed (robot, block, obstacles) scene. Immutable; each query
    allocates its own pinocchio Data and coal request/result objects.

    ``pair_names`` (P,) are ``"<body>|<obstacle>"``; the arrays returned by the queries follow
    this order.
    """

    robot: RobotModel
    obstacles: tuple[Box, ...]
    bodies: tuple[_Body, ...]
    pair_body: np.ndarray  # (P,) body index
    pair_obstacle: np.ndarray  # (P,) obstacle index
    pair_names: tuple[str, ...]
    skipped_pairs: Mapping[str, str]
    broad_phase_m: float
    #: (P, nv) m/rad: pair ``p``'s distance changes by at most ``lever_arms[p] @ |Δq|`` between
    #: configurations ``q`` and ``q + Δq`` (a signed distance is 1-Lipschitz in the motion of
    #: the body's points; :func:`_lever_arms`)
    lever_arms: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    # Owns the obstacle shapes: coal's distance functors below keep only C++ pointers to them
    # (dropping this field lets the shapes be freed under the functors: a segfault).
    _obstacle_geoms: tuple = field(repr=False, compare=False, default=())
    _obstacle_tfs: tuple = field(repr=False, compare=False, default=())
    # Per-query constants, stacked once in ``build`` so a query is a few array operations:
    # per body the joint, placement and bounding sphere; per pair the obstacle frame and coal
    # distance functors (cheaper per call than coal.distance for a fixed pair of shapes) for the
    # body's geometry and, where it has one, its fallback polytope.
    _body_arrays: tuple = field(repr=False, compare=False, default=())
    _pair_arrays: tuple = field(repr=False, compare=False, default=())
    _pair_distance: tuple = field(repr=False, compare=False, default=())

    @classmethod
    def build(
        cls,
        robot: RobotModel,
        block: BlockSpec | None,
        obstacles: list[Box] | tuple[Box, ...],
        *,
        broad_phase_m: float = 0.10,
    ) -> CollisionModel:
        """Collision model of ``robot`` + gripper (+ ``block`` at the tool) vs ``obstacles``."""
        obstacles = tuple(obstacles)
        for obs in obstacles:
            if not isinstance(obs, Box):
                raise TypeError(f"CollisionModel.build: obstacles must be Box, got {obs!r}")
        names = [o.name for o in obstacles]
        if len(set(names)) != len(names):
            raise ValueError(f"CollisionModel.build: obstacle names must be unique, got {names}")
        if not broad_phase_m > 0:
            raise ValueError(
                f"CollisionModel.build: broad_phase_m must be > 0, got {broad_phase_m}"
            )
        bodies, ignored = _robot_bodies(robot, block)
        skipped: dict[str, str] = {}
        shoulder_origin = robot.model.jointPlacements[1].translation
        pair_body, pair_obs, pair_names = [], [], []
        for oi, obs in enumerate(obstacles):
            for link in ignored:
                if link == "base_link":
                    reason = "base_link is fixed: its distance is constant"
                else:
                    reason = "placeholder geometry inside the flange/gripper"
                skipped[f"{link}|{obs.name}"] = reason
            far = float(obs.signed_distance_to_points(shoulder_origin))
            for bi, body in enumerate(bodies):
                name = f"{body.name}|{obs.name}"
                reach = _reach_bound(robot, body)
                if far > reach:
                    skipped[name] = (
                        f"out of reach: obstacle {far:.3f} m from the shoulder, body reach "
                        f"≤ {reach:.3f} m"
                    )
                    continue
                pair_body.append(bi)
                pair_obs.append(oi)
                pair_names.append(name)
        geoms = tuple(coal.Box(*o.size) for o in obstacles)
        tfs = tuple(coal.Transform3s(o.rotation, o.center.copy()) for o in obstacles)
        body_arrays = (
            np.array([b.joint_id for b in bodies], dtype=int),
            np.array([b.placement.rotation for b in bodies]).reshape(-1, 3, 3),
            np.array([b.placement.translation for b in bodies]).reshape(-1, 3),
            np.array([b.sphere_center for b in bodies]).reshape(-1, 3),
            np.array([b.sphere_radius for b in bodies], dtype=float),
        )
        pair_arrays = (
            np.array([obstacles[o].center for o in pair_obs]).reshape(-1, 3),
            np.array([obstacles[o].rotation for o in pair_obs]).reshape(-1, 3, 3),
            np.array([obstacles[o].size / 2.0 for o in pair_obs]).reshape(-1, 3),
        )
        pair_distance = tuple(
            (
                coal.ComputeDistance(bodies[b].geometry, geoms[o]),
                None
                if bodies[b].polytope is None
                else coal.ComputeDistance(bodies[b].polytope, geoms[o]),
            )
            for b, o in zip(pair_body, pair_obs, strict=True)
        )
        return cls(
            robot=robot,
            obstacles=obstacles,
            bodies=tuple(bodies),
            pair_body=np.asarray(pair_body, dtype=int),
            pair_obstacle=np.asarray(pair_obs, dtype=int),
            pair_names=tuple(pair_names),
            skipped_pairs=MappingProxyType(skipped),
            broad_phase_m=float(broad_phase_m),
            lever_arms=np.array(
                [_lever_arms(robot, bodies[b]) for b in pair_body], dtype=float
            ).reshape(len(pair_body), robot.model.nv),
            _obstacle_geoms=geoms,
            _obstacle_tfs=tfs,
            _body_arrays=body_arrays,
            _pair_arrays=pair_arrays,
            _pair_distance=pair_distance,
        )

    @property
    def n_pairs(self) -> int:
        return len(self.pair_names)

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.bodies)

    # ------------------------------------------------------------------ queries
    def distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distances (P,) m at one configuration ``q`` (6,)."""
        return self.distances_batch(np.asarray(q, dtype=float).reshape(1, -1))[0]

    def distances_and_gradients(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (P,) m and their gradients (P, 6) m/rad at ``q`` (6,)."""
        d, g = self.distances_and_gradients_batch(np.asarray(q, dtype=float).reshape(1, -1))
        return d[0], g[0]

    def distances_batch(
        self, q: np.ndarray, nearest: int | None = None, only: np.ndarray | None = None
    ) -> np.ndarray:
        """Signed distances (N, P) m for configurations ``q`` (N, 6).

        With ``nearest = K`` only the K nearest pairs of each waypoint are guaranteed exact: a
        pair whose bounding-sphere lower bound is no smaller than the K-th smallest exact
        distance found at that waypoint keeps the lower bound (it cannot be among the K
        nearest), which saves most exact queries near obstacles. Without it every pair within
        ``broad_phase_m`` is exact. ``only`` (N, P) bool: measure just these (configuration,
        pair) entries; the others report the bounding-sphere value, which is a lower bound only
        while the sphere's centre is outside the box (the caller supplies its own bound)."""
        return self._query(q, gradients=False, nearest=nearest, only=only)[0]

    def distances_and_gradients_batch(
        self, q: np.ndarray, nearest: int | None = None, only: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (N, P) m and gradients (N, P, 6) m/rad for ``q`` (N, 6);
        ``nearest`` and ``only`` as in :meth:`distances_batch`."""
        d, g = self._query(q, gradients=True, nearest=nearest, only=only)
        return d, g

    def min_distance(self, q: np.ndarray) -> tuple[float, str]:
        """Smallest signed distance over pairs and waypoints of ``q`` ((6,) or (N, 6)), with the
        pair name (``(inf, "")`` when no pair is kept)."""
        d = self.distances_batch(np.atleast_2d(np.asarray(q, dtype=float)))
        if d.size == 0:
            return float("inf"), ""
        k, p = np.unravel_index(int(np.argmin(d)), d.shape)
        return float(d[k, p]), self.pair_names[p]

    # ------------------------------------------------------------------ internals
    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.robot.nq:
            raise ValueError(
                f"collision query: q must have shape (N, {self.robot.nq}), got {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            raise ValueError("collision query: q contains non-finite values")
        return q

    def _query(
        self,
        q: np.ndarray,
        gradients: bool,
        nearest: int | None = None,
        only: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        q = self._check_q(q)
        n = q.shape[0]
        model = self.robot.model
        data = model.createData()
        nj = model.njoints
        homog = np.empty((n, nj, 4, 4))
        homog[:, 0] = np.eye(4)
        jac = np.empty((n, 6, model.nv)) if gradients else None
        omi = data.oMi
        for k in range(n):
            if gradients:
                pin.computeJointJacobians(model, data, q[k])
                jac[k] = data.J
            else:
                pin.forwardKinematics(model, data, q[k])
            for j in range(1, nj):
                homog[k, j] = omi[j].homogeneous
        rot_j = homog[:, :, :3, :3]
        pos_j = homog[:, :, :3, 3]
        # World poses of all bodies: (N, B, 3, 3), (N, B, 3).
        b_joint, b_rot, b_pos, sph_c, sph_r = self._body_arrays
        rj = rot_j[:, b_joint]
        w_rot = rj @ b_rot
        # matmul, not einsum, throughout: ~15x faster on these small stacked arrays
        w_pos = (rj @ b_pos[:, :, None])[..., 0] + pos_j[:, b_joint]
        centres = (w_rot @ sph_c[:, :, None])[..., 0] + w_pos  # (N, B, 3)

        pb = self.pair_body
        # Broad phase, all pairs at once: distance from each body's bounding sphere to the box
        # (a lower bound of the pair's distance; exact only where it is below broad_phase_m).
        box_centre, box_rot, box_half = self._pair_arrays
        c = centres[:, pb]  # (N, P, 3)
        local = ((c - box_centre)[:, :, None, :] @ box_rot)[:, :, 0, :]  # box frame
        closest = (box_rot @ np.clip(local, -box_half, box_half)[..., None])[..., 0]
        delta = closest + box_centre - c
        out_d = np.linalg.norm(delta, axis=2)
        dist = out_d - sph_r[pb]
        with np.errstate(invalid="ignore", divide="ignore"):
            normal = delta / out_d[:, :, None]
        witness = c.copy()
        exact = ~(dist > self.broad_phase_m)
        if only is not None:
            exact &= np.asarray(only, dtype=bool).reshape(exact.shape)
        req = coal.DistanceRequest()
        req.gjk_tolerance = 1e-9
        req.epa_tolerance = 1e-9
        res = coal.DistanceResult()
        wp, pairs = np.nonzero(exact)
        lower = np.zeros(len(wp))
        if nearest is not None:
            # A lower bound of the signed distance also inside the box: with the sphere centre
            # at depth D below the box surface the body penetrates at most D + r (the broad
            # phase's ``dist`` is −r there, not a bound).
            lower = dist[wp, pairs]
            depth = np.min(box_half[pairs] - np.abs(local[wp, pairs]), axis=1)
            inside = depth >= 0.0
            if np.any(inside):
                lower = np.where(inside, -(depth + sph_r[pb[pairs]]), lower)
            # per waypoint in ascending lower bound, so that the pruning below can stop early
            order = np.lexsort((lower, wp))
            wp, pairs, lower = wp[order], pairs[order], lower[order]
        # The loop runs once per exact query (hundreds per call near obstacles): Python ints and
        # lists instead of numpy scalars, and one scatter into the arrays afterwards, halve its
        # overhead per query.
        lower = lower.tolist()
        bodies = pb[pairs].tolist()
        pair_fns = self._pair_distance
        pair_obstacle_tf = [self._obstacle_tfs[o] for o in self.pair_obstacle.tolist()]
        done_k, done_p, done_d, done_n, done_w = [], [], [], [], []
        failed = []
        pruned_k, pruned_p, pruned_d = [], [], []
        found: list[float] = []  # exact distances of the current waypoint (with ``nearest``)
        current = -1
        for k, pi, bi, lb in zip(wp.tolist(), pairs.tolist(), bodies, lower, strict=True):
            if nearest is not None:
                if k != current:
                    current, found = k, []
                elif len(found) >= nearest and lb >= sorted(found)[nearest - 1]:
                    # exact distance ≥ lower bound ≥ K-th nearest: not among the K; report
                    # the bound (the broad phase's −r is none for a centre inside the box)
                    pruned_k.append(k)
                    pruned_p.append(pi)
                    pruned_d.append(lb)
                    continue
            res.clear()
            tf = coal.Transform3s(w_rot[k, bi], w_pos[k, bi])
            exact_fn, polytope_fn = pair_fns[pi]
            obstacle_tf = pair_obstacle_tf[pi]
            exact_fn(tf, obstacle_tf, req, res)
            d = res.min_distance
            if not abs(d) < _FAILED_DISTANCE_M and polytope_fn is not None:
                res.clear()
                polytope_fn(tf, obstacle_tf, req, res)
                d = res.min_distance
            if not abs(d) < _FAILED_DISTANCE_M:
                failed.append((k, pi))
                continue
            done_k.append(k)
            done_p.append(pi)
            done_d.append(d)
            if gradients:
                # copies: coal returns views of the result object, which the next query reuses
                done_n.append(np.array(res.normal))
                done_w.append(np.array(res.getNearestPoint1()))
            found.append(d)
        if pruned_k:
            dist[pruned_k, pruned_p] = pruned_d
        if done_k:
            dist[done_k, done_p] = done_d
            if gradients:
                normal[done_k, done_p] = done_n
                witness[done_k, done_p] = done_w
        for k, pi in failed:
            # No polytope to retry with (none has failed in our tests): keep the bounding
            # sphere's signed lower bound, with a finite normal even at the box centre.
            if not np.all(np.isfinite(normal[k, pi])):
                towards = box_centre[pi] - c[k, pi]
                normal[k, pi] = towards / max(float(np.linalg.norm(towards)), 1e-12)
        if not gradients:
            return dist, None
        # ∂d/∂q = −nᵀ(J_lin − [p]× J_ang) = −nᵀ J_lin + (n × p)ᵀ J_ang, joints up to the body's.
        pair_joint = b_joint[pb]
        j_lin = jac[:, :3, :]
        j_ang = jac[:, 3:, :]
        n_x_p = np.cross(normal, witness)
        grad = -(normal @ j_lin) + n_x_p @ j_ang  # (N, P, 3) @ (N, 3, nv)
        # Joint columns beyond the body's joint do not move it (joint index j ↔ column j-1).
        mask = np.arange(1, model.nv + 1)[None, :] <= pair_joint[:, None]
        grad *= mask[None, :, :]
        return dist, grad
