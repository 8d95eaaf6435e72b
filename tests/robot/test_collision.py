"""coal signed distances robot/gripper/block × box obstacles and their q-gradients."""

from __future__ import annotations

import numpy as np
import pytest

from gompst.robot.collision import Box, CollisionModel
from gompst.robot.model import BlockSpec


@pytest.fixture(scope="module")
def block():
    return BlockSpec.steel(1.5, (0.1, 0.1), 7850.0)


@pytest.fixture(scope="module")
def scene():
    return [
        Box("table", [0.0, 0.0, -0.05], [2.0, 2.0, 0.1]),
        Box("wall", [0.55, 0.0, 0.15], [0.5, 0.1, 0.3], yaw_rad=0.2),
    ]


@pytest.fixture(scope="module")
def exact_model(robot, block, scene):
    return CollisionModel.build(robot, block, scene, broad_phase_m=np.inf)


def _fd(model, q, h=1e-6):
    d0 = model.distances_batch(q)
    fwd = np.empty(q.shape[:1] + d0.shape[1:] + (6,))
    bwd = np.empty_like(fwd)
    for j in range(6):
        qp, qm = q.copy(), q.copy()
        qp[:, j] += h
        qm[:, j] -= h
        fwd[..., j] = (model.distances_batch(qp) - d0) / h
        bwd[..., j] = (d0 - model.distances_batch(qm)) / h
    return 0.5 * (fwd + bwd), np.abs(fwd - bwd).max(axis=-1)


@pytest.mark.parametrize("broad_phase", [np.inf, 0.10])
def test_gradients_match_finite_differences(robot, block, scene, broad_phase):
    model = CollisionModel.build(robot, block, scene, broad_phase_m=broad_phase)
    rng = np.random.default_rng(11)
    q = robot.home_q + rng.uniform(-0.4, 0.4, (60, 6))
    _d, g = model.distances_and_gradients_batch(q)
    fd, kink = _fd(model, q)
    smooth = kink < 1e-5  # away from closest-feature switches
    assert smooth.mean() > 0.95
    err = np.abs(fd - g).max(axis=-1)
    assert np.max(err[smooth]) < 1e-4, np.max(err[smooth])
    assert np.quantile(err[smooth], 0.95) < 1e-6
    # Gradients are not trivially zero.
    assert np.median(np.linalg.norm(g, axis=-1)) > 0.05


def test_known_distance_below_and_beside_block(robot, block):
    q = robot.home_q
    tool = robot.tool_pose(q)
    assert tool.rotation[2, 2] == pytest.approx(-1.0, abs=1e-6)
    bottom = tool.translation[2] - block.size_m[2]
    gap = 0.05
    below = Box(
        "below", [tool.translation[0], tool.translation[1], bottom - gap - 0.05], [0.6, 0.6, 0.1]
    )
    model = CollisionModel.build(robot, block, [below], broad_phase_m=np.inf)
    d = dict(zip(model.pair_names, model.distances(q), strict=True))
    assert d["block|below"] == pytest.approx(gap, abs=1e-6)
    # The cups' lip plane is the block's top face: one block height farther.
    assert d["gripper_cups|below"] == pytest.approx(gap + block.size_m[2], abs=1e-6)
    # Beside the block, 3 cm from its +x face (block edges are world-aligned at home).
    side_x = tool.translation[0] + block.size_m[0] / 2 + 0.03
    beside = Box("beside", [side_x + 0.05, tool.translation[1], bottom + 0.005], [0.1, 0.1, 0.01])
    model = CollisionModel.build(robot, block, [beside], broad_phase_m=np.inf)
    d = dict(zip(model.pair_names, model.distances(q), strict=True))
    assert d["block|beside"] == pytest.approx(0.03, abs=1e-6)


def test_penetration_is_negative(robot, block):
    q = robot.home_q
    tool = robot.tool_pose(q)
    bottom = tool.translation[2] - block.size_m[2]
    depth = 0.008
    box = Box(
        "slab", [tool.translation[0], tool.translation[1], bottom + depth - 0.05], [0.6, 0.6, 0.1]
    )
    model = CollisionModel.build(robot, block, [box], broad_phase_m=0.1)
    d, g = model.distances_and_gradients(q)
    named = dict(zip(model.pair_names, d, strict=True))
    assert named["block|slab"] == pytest.approx(-depth, abs=1e-6)
    # Gradient points the way that lifts the block: a small step along it increases d.
    i = model.pair_names.index("block|slab")
    step = 1e-4 * g[i] / np.linalg.norm(g[i])
    assert model.distances(q + step)[i] > named["block|slab"]


def test_broad_phase_bounds_are_conservative_and_exact_when_near(robot, block, scene, exact_model):
    fast = CollisionModel.build(robot, block, scene, broad_phase_m=0.10)
    assert fast.pair_names == exact_model.pair_names
    rng = np.random.default_rng(3)
    q = robot.home_q + rng.uniform(-0.8, 0.8, (80, 6))
    d_fast = fast.distances_batch(q)
    d_exact = exact_model.distances_batch(q)
    assert np.all(d_fast <= d_exact + 1e-9)
    near = d_fast <= 0.10
    np.testing.assert_allclose(d_fast[near], d_exact[near], atol=1e-9)
    assert np.any(~near)  # the broad phase did prune something


def test_batch_matches_single_and_shapes(robot, exact_model):
    rng = np.random.default_rng(8)
    q = robot.home_q + rng.uniform(-0.3, 0.3, (4, 6))
    d, g = exact_model.distances_and_gradients_batch(q)
    assert d.shape == (4, exact_model.n_pairs)
    assert g.shape == (4, exact_model.n_pairs, 6)
    d1, g1 = exact_model.distances_and_gradients(q[2])
    np.testing.assert_allclose(d1, d[2])
    np.testing.assert_allclose(g1, g[2])
    np.testing.assert_allclose(exact_model.distances_batch(q), d)
    # A body on joint j does not depend on later joints.
    i = exact_model.pair_names.index("upper_arm_link|table")
    np.testing.assert_array_equal(g[:, i, 2:], 0.0)


def test_skipped_pairs_have_reasons(robot, block):
    far = Box("far", [5.0, 0.0, 0.5], [0.2, 0.2, 0.2])
    table = Box("table", [0.0, 0.0, -0.05], [2.0, 2.0, 0.1])
    model = CollisionModel.build(robot, block, [table, far])
    assert "base_link|table" in model.skipped_pairs
    assert "fixed" in model.skipped_pairs["base_link|table"]
    assert not any(name.endswith("|far") for name in model.pair_names)
    assert "out of reach" in model.skipped_pairs["block|far"]
    assert "block|table" in model.pair_names
    only_far = CollisionModel.build(robot, block, [far])
    assert only_far.n_pairs == 0
    assert only_far.distances_and_gradients_batch(np.zeros((2, 6)))[1].shape == (2, 0, 6)
    assert only_far.min_distance(robot.home_q) == (float("inf"), "")
    no_block = CollisionModel.build(robot, None, [table])
    assert not any(name.startswith("block|") for name in no_block.pair_names)


def test_min_distance_reports_pair(robot, exact_model):
    value, pair = exact_model.min_distance(robot.home_q)
    d = exact_model.distances(robot.home_q)
    assert value == pytest.approx(d.min())
    assert pair == exact_model.pair_names[int(np.argmin(d))]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"name": "", "center": [0, 0, 0], "size": [1, 1, 1]}, "name"),
        ({"name": "b", "center": [0, 0], "size": [1, 1, 1]}, "center"),
        ({"name": "b", "center": [0, 0, 0], "size": [1, -1, 1]}, "size"),
        ({"name": "b", "center": [0, 0, np.nan], "size": [1, 1, 1]}, "center"),
        ({"name": "b", "center": [0, 0, 0], "size": [1, 1, 1], "yaw_rad": np.inf}, "yaw"),
    ],
)
def test_box_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Box(**kwargs)


def test_build_rejects_duplicate_names_and_bad_q(robot):
    b = Box("b", [1, 0, 0], [0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match="unique"):
        CollisionModel.build(robot, None, [b, b])
    model = CollisionModel.build(robot, None, [b])
    with pytest.raises(ValueError, match="shape"):
        model.distances_batch(np.zeros((3, 5)))


def test_box_signed_distance_to_points():
    box = Box("b", [1.0, 2.0, 0.5], [2.0, 1.0, 1.0], yaw_rad=np.pi / 2)
    # After a 90° yaw the box spans 1 m in x and 2 m in y.
    pts = np.array([[1.0, 2.0, 0.5], [2.0, 2.0, 0.5], [1.0, 3.5, 0.5], [1.0, 2.0, 2.0]])
    np.testing.assert_allclose(box.signed_distance_to_points(pts), [-0.5, 0.5, 0.5, 1.0])


def test_deep_adapter_penetration_is_measured_not_a_failure_marker(robot):
    """coal's EPA returns −DBL_MAX for this cylinder–box penetration (the gripper adapter deep in
    the 0.9 m problem's obstacle, a configuration an SQP trial step reached); the query measures
    it on the adapter's circumscribed prism instead: a finite negative distance and gradient."""
    from gompst.config import REPO_ROOT
    from gompst.problem import load_problem

    problem = load_problem(REPO_ROOT / "conf" / "problem" / "files" / "transport_0.9m.yaml")
    block = BlockSpec.steel(2.1, (0.1, 0.1), 7850.0)
    model = CollisionModel.build(robot, block, list(problem.obstacles), broad_phase_m=np.inf)
    q = np.array([[-0.1063, -1.5115, 2.4573, -2.3265, -1.6512, 1.1285]])
    d, g = model.distances_and_gradients_batch(q)
    assert np.all(np.isfinite(d))
    assert np.all(np.isfinite(g))
    adapter = [i for i, n in enumerate(model.pair_names) if n.startswith("gripper_adapter|")]
    assert adapter
    assert np.all(d[0, adapter] > -0.1)
    assert np.min(d[0, adapter]) < 0.0


def test_adapter_prism_agrees_with_the_cylinder_where_coal_measures_both():
    """The fallback prism circumscribes the adapter cylinder: at random configurations its
    distances are at most 0.3 mm smaller than the cylinder's, never larger."""
    import coal

    from gompst.robot.collision import _prism_around_cylinder

    cylinder = coal.Cylinder(0.0315, 0.045)
    prism = _prism_around_cylinder(0.0315, 0.045)
    box = coal.Box(0.5, 0.1, 0.3)
    box_tf = coal.Transform3s(np.eye(3), np.zeros(3))
    rng = np.random.default_rng(7)
    req = coal.DistanceRequest()
    for _ in range(200):
        axis, angle = rng.normal(size=3), rng.uniform(0, np.pi)
        axis /= np.linalg.norm(axis)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rot = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
        tf = coal.Transform3s(rot, rng.uniform(-0.4, 0.4, 3) + np.array([0.0, 0.12, 0.0]))
        a, b = coal.DistanceResult(), coal.DistanceResult()
        coal.distance(cylinder, tf, box, box_tf, req, a)
        coal.distance(prism, tf, box, box_tf, req, b)
        if a.min_distance > 0.0:  # separated: both exact (GJK)
            assert -3e-4 - 1e-9 <= b.min_distance - a.min_distance <= 1e-9


def test_model_owns_the_shapes_its_distance_functors_use(robot, block, scene):
    """coal's per-pair distance functors hold only C++ pointers to the shapes: a model whose
    builder's locals are gone (and collected) must still answer, and answer the same."""
    import gc

    def build():
        return CollisionModel.build(robot, block, list(scene), broad_phase_m=np.inf)

    model = build()
    gc.collect()
    q = robot.home_q[None, :] + np.linspace(-0.3, 0.3, 5)[:, None]
    d, g = model.distances_and_gradients_batch(q)
    d_ref, g_ref = build().distances_and_gradients_batch(q)
    np.testing.assert_array_equal(d, d_ref)
    np.testing.assert_array_equal(g, g_ref)


def test_nearest_k_is_exact_where_it_counts_and_a_bound_elsewhere(robot, block, scene):
    """``nearest=K`` skips exact queries that cannot change a waypoint's K nearest pairs: those
    K (values and gradients) equal the full query's, and every other value is a lower bound of
    the exact distance — also for pairs deep in an obstacle, where a bounding sphere's centre
    lies inside the box (400 seeded configurations, many penetrating the wall)."""
    model = CollisionModel.build(robot, block, scene)
    rng = np.random.default_rng(7)
    q = robot.home_q + rng.uniform(-0.9, 0.9, (400, 6))
    d_full, g_full = model.distances_and_gradients_batch(q)
    assert np.mean(d_full.min(axis=1) < 0.0) > 0.1  # the sample does penetrate
    exact = CollisionModel.build(robot, block, scene, broad_phase_m=np.inf).distances_batch(q)
    for k in (1, 3, 5):
        d, g = model.distances_and_gradients_batch(q, nearest=k)
        np.testing.assert_array_equal(model.distances_batch(q, nearest=k), d)
        order_full = np.argsort(d_full, axis=1, kind="stable")[:, :k]
        order = np.argsort(d, axis=1, kind="stable")[:, :k]
        np.testing.assert_array_equal(order, order_full)
        rows = np.arange(len(q))[:, None]
        np.testing.assert_array_equal(d[rows, order], d_full[rows, order_full])
        np.testing.assert_array_equal(g[rows, order], g_full[rows, order_full])
        assert np.all(d <= exact + 1e-9)
