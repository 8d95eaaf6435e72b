"""The learned constraint: values, start padding, and Jacobians against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gompst.constraints.base import TrajectoryConstraint
from gompst.constraints.learned import (
    LearnedSuctionConstraint,
    g_along_trajectory,
    network_inputs,
    window_index,
)
from gompst.learn.mlp import SuctionMLP
from gompst.learn.modelfile import ModelCard, ModelFileError, load_model, save_model
from gompst.robot.specific_force import specific_force, specific_force_jacobian


def make_net(h: int, seed: int) -> SuctionMLP:
    gen = torch.Generator().manual_seed(seed)
    net = SuctionMLP(h, (16, 16))
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen) * 0.5)
    mean = torch.tensor([0.0, 0.0, -9.81] * h + [1.5])
    std = torch.tensor([4.0, 4.0, 4.0] * h + [0.3])
    net.set_normalisation(mean, std)
    return net


def test_window_index_padding_rule():
    idx = window_index(5, 3)
    assert idx.tolist() == [[0, 0, 0], [0, 0, 1], [0, 1, 2], [1, 2, 3], [2, 3, 4]]
    assert window_index(4, 1).tolist() == [[0], [1], [2], [3]]


@pytest.mark.parametrize("h", [1, 6])
def test_values_are_network_on_padded_windows(robot, make_trajectory, h):
    q, qd, qdd = make_trajectory(robot, 9, seed=3)
    net = make_net(h, seed=h)
    con = LearnedSuctionConstraint(robot, net, mass_kg=1.5, d_safe=0.5)
    assert isinstance(con, TrajectoryConstraint)
    out = con.evaluate(q, qd, qdd)
    s = specific_force(robot, q, qd, qdd)
    # Manual windows with explicit s_0 padding, evaluated by the float32 module directly.
    for t in range(9):
        win = [s[max(t - h + 1 + j, 0)] for j in range(h)]
        x = torch.tensor(np.concatenate([*win, [1.5]]), dtype=torch.float32)[None]
        assert out.value[t] == pytest.approx(float(net(x).detach()[0]), abs=1e-5)
    assert np.all(out.upper == 0.5)
    assert out.index.shape == (9, h)
    np.testing.assert_allclose(con.values(q, qd, qdd).value, out.value, atol=1e-12)
    if h > 1:
        # Row 0's whole window is s_0: its dense Jacobian touches waypoint 0 only.
        dense = out.dense_jacobian(9).reshape(9, 9, 18)
        assert np.abs(dense[0, 1:]).max() == 0.0
        assert np.abs(dense[0, 0]).max() > 0.0


@pytest.mark.parametrize("scale", ["probability", "logit"])
@pytest.mark.parametrize(("h", "seed"), [(1, 11), (6, 12)])
def test_dense_jacobian_matches_finite_differences(
    robot, make_trajectory, fd_jacobian, h, seed, scale
):
    n = 10
    q, qd, qdd = make_trajectory(robot, n, seed=seed)
    con = LearnedSuctionConstraint(robot, make_net(h, seed), mass_kg=1.7, d_safe=0.5, scale=scale)
    out = con.evaluate(q, qd, qdd)
    dense = out.dense_jacobian(n)
    fd = fd_jacobian(lambda a, b, c: con.values(a, b, c).value, q, qd, qdd, eps=1e-6)
    scale = np.abs(fd).max()
    assert scale > 1e-4, "test trajectory must give a non-trivial gradient"
    np.testing.assert_allclose(dense, fd, atol=1e-6 * max(scale, 1.0), rtol=1e-4)


@pytest.mark.parametrize("scale", ["probability", "logit"])
def test_one_pass_gradient_equals_vmap_jacrev(scale):
    rng = np.random.default_rng(5)
    h = 6
    net = make_net(h, seed=2).double().eval()
    con = LearnedSuctionConstraint.__new__(LearnedSuctionConstraint)
    con.h, con.mass_kg, con.scale = h, 1.3, scale
    con._net = net
    f = net.logits if scale == "logit" else net
    s = rng.normal([0, 0, -9.81], 5.0, size=(20, 3))
    g, grad = con.value_and_input_gradient(s)
    x = torch.from_numpy(network_inputs(s, 1.3, h))
    jac = torch.func.vmap(torch.func.jacrev(lambda v: f(v[None])[0]))(x)
    np.testing.assert_allclose(grad.reshape(20, -1), jac[:, : 3 * h].detach().numpy(), atol=1e-12)
    np.testing.assert_allclose(g, f(x).detach().numpy(), atol=1e-12)


def test_logit_scale_has_the_same_feasible_set(robot, make_trajectory):
    q, qd, qdd = make_trajectory(robot, 12, seed=21)
    net = make_net(6, seed=4)
    for d_safe in (0.05, 0.5, 0.95):
        prob = LearnedSuctionConstraint(robot, net, mass_kg=1.5, d_safe=d_safe)
        logit = LearnedSuctionConstraint(robot, net, mass_kg=1.5, d_safe=d_safe, scale="logit")
        p, z = prob.values(q, qd, qdd), logit.values(q, qd, qdd)
        np.testing.assert_allclose(1.0 / (1.0 + np.exp(-z.value)), p.value, rtol=1e-9, atol=1e-12)
        assert logit.upper_bound == pytest.approx(np.log(d_safe / (1.0 - d_safe)))
        np.testing.assert_array_equal(p.value <= p.upper, z.value <= z.upper)
    with pytest.raises(ValueError, match="d_safe must be > 0"):
        LearnedSuctionConstraint(robot, net, mass_kg=1.5, d_safe=0.0, scale="logit")
    with pytest.raises(ValueError, match="scale must be"):
        LearnedSuctionConstraint(robot, net, mass_kg=1.5, d_safe=0.5, scale="odds")


def test_bad_arguments(robot, tmp_path):
    net = make_net(1, 0)
    with pytest.raises(ValueError, match="d_safe"):
        LearnedSuctionConstraint(robot, net, mass_kg=1.5, d_safe=1.0)
    with pytest.raises(ValueError, match="mass_kg"):
        LearnedSuctionConstraint(robot, net, mass_kg=0.0, d_safe=0.5)
    card = ModelCard(
        h=1,
        t_step_s=0.024,
        hidden_sizes=(16, 16),
        normalisation={
            "mean": net.input_mean.tolist(),
            "std": net.input_std.tolist(),
        },
        training_data_hash="none",
    )
    path = tmp_path / "m.pt"
    save_model(path, net, card)
    with pytest.raises(ModelFileError, match="t_step_s"):
        LearnedSuctionConstraint(robot, path, mass_kg=1.5, d_safe=0.5, t_step_s=0.016)
    con = LearnedSuctionConstraint(robot, load_model(path), 1.5, 0.5, t_step_s=0.024)
    q = np.tile(robot.home_q, (3, 1))
    with pytest.raises(ValueError, match="shapes differ"):
        con.evaluate(q, np.zeros((2, 6)), np.zeros((3, 6)))


def _save(net: SuctionMLP, path, t_step_s: float = 0.024):
    card = ModelCard(
        h=net.h,
        t_step_s=t_step_s,
        hidden_sizes=(16, 16),
        normalisation={"mean": net.input_mean.tolist(), "std": net.input_std.tolist()},
        training_data_hash="none",
    )
    save_model(path, net, card)
    return path


def _manual_probabilities(net: SuctionMLP, s: np.ndarray, mass_kg: float) -> np.ndarray:
    """The float32 module on explicitly padded windows, oldest first, then the mass."""
    h = net.h
    out = []
    for t in range(s.shape[0]):
        win = [s[max(t - h + 1 + j, 0)] for j in range(h)]
        x = torch.tensor(np.concatenate([*win, [mass_kg]]), dtype=torch.float32)[None]
        out.append(float(net(x).detach()[0]))
    return np.array(out)


@pytest.mark.parametrize("scale", ["probability", "logit"])
def test_probabilities_are_probabilities_in_either_scale(robot, make_trajectory, scale):
    """``probabilities`` is g_θ itself whatever the rows' scale, on the padded windows and the
    constraint's mass."""
    q, qd, qdd = make_trajectory(robot, 8, seed=8)
    net = make_net(6, seed=9)
    con = LearnedSuctionConstraint(robot, net, mass_kg=1.9, d_safe=0.5, scale=scale)
    s = specific_force(robot, q, qd, qdd)
    g = con.probabilities(s)
    assert g.shape == (8,)
    np.testing.assert_allclose(g, _manual_probabilities(net, s, 1.9), atol=1e-5)
    assert np.all((g > 0.0) & (g < 1.0))
    assert np.ptp(g) > 1e-3, "the test trajectory must give different windows"


def test_g_along_trajectory_reads_the_model_file_at_the_trajectorys_step(
    robot, make_trajectory, tmp_path
):
    from types import SimpleNamespace

    net = make_net(6, seed=13)
    path = _save(net, tmp_path / "m.pt", t_step_s=0.024)
    q, qd, qdd = make_trajectory(robot, 7, seed=14)
    traj = SimpleNamespace(q=q, qd=qd, qdd=qdd, t_step_s=np.float64(0.024))
    g = g_along_trajectory(robot, path, 1.6, traj)
    np.testing.assert_allclose(
        g, _manual_probabilities(net, specific_force(robot, q, qd, qdd), 1.6), atol=1e-5
    )
    # d_safe is the constraint's bound only: g_θ does not depend on it
    np.testing.assert_array_equal(g_along_trajectory(robot, path, 1.6, traj, d_safe=0.05), g)
    with pytest.raises(ModelFileError, match="t_step_s"):
        g_along_trajectory(robot, path, 1.6, SimpleNamespace(q=q, qd=qd, qdd=qdd, t_step_s=0.016))
    broken = tmp_path / "broken.pt"
    broken.write_bytes(b"not a model")
    (tmp_path / "broken.json").write_bytes((tmp_path / "m.json").read_bytes())
    with pytest.raises(ModelFileError, match=r"broken\.pt"):
        g_along_trajectory(robot, broken, 1.6, traj)


def test_a_loaded_model_is_checked_against_the_trajectorys_step(tmp_path, robot):
    net = make_net(2, seed=21)
    path = _save(net, tmp_path / "m.pt", t_step_s=0.024)
    loaded = load_model(path)
    # without a step to check, a loaded model is taken as it is
    assert LearnedSuctionConstraint(robot, loaded, 1.5, 0.5).h == 2
    LearnedSuctionConstraint(robot, loaded, 1.5, 0.5, t_step_s=0.024 + 1e-12)
    with pytest.raises(ModelFileError) as err:
        LearnedSuctionConstraint(robot, loaded, 1.5, 0.5, t_step_s=0.032)
    assert str(err.value) == (
        f"{loaded.path}: model was trained with t_step_s=0.024, the trajectory uses 0.032"
    )
    # a path is checked when it is loaded, before the card is read into a LoadedModel
    with pytest.raises(ModelFileError, match=r"m\.json: model was trained with t_step_s=0\.024"):
        LearnedSuctionConstraint(robot, path, 1.5, 0.5, t_step_s=0.032)


def test_arguments_are_refused_with_what_was_given(robot):
    net = make_net(1, 0)
    with pytest.raises(
        TypeError, match=r"^model must be a LoadedModel, SuctionMLP or path, got <class 'int'>$"
    ):
        LearnedSuctionConstraint(robot, 42, mass_kg=1.5, d_safe=0.5)
    for mass in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=f"^mass_kg must be > 0, got {mass}$"):
            LearnedSuctionConstraint(robot, net, mass_kg=mass, d_safe=0.5)
    assert LearnedSuctionConstraint(robot, net, mass_kg=0.5, d_safe=0.0).mass_kg == 0.5
    with pytest.raises(
        ValueError, match=r"^d_safe must be > 0 with scale='logit' \(logit 0 is -inf\)$"
    ):
        LearnedSuctionConstraint(robot, net, mass_kg=1.5, d_safe=0.0, scale="logit")


def test_the_callers_network_is_left_as_it_was(robot):
    """The constraint evaluates a float64 copy: the caller's float32 module, which may be in
    training, keeps its dtype and its parameters' gradient flags."""
    net = make_net(3, seed=5)
    before = [p.detach().clone() for p in net.parameters()]
    con = LearnedSuctionConstraint(robot, net, mass_kg=1.5, d_safe=0.5)
    assert all(p.dtype == torch.float32 for p in net.parameters())
    assert all(p.requires_grad for p in net.parameters())
    assert all(p.dtype == torch.float64 for p in con._net.parameters())
    for p, b in zip(net.parameters(), before, strict=True):
        assert torch.equal(p, b)


def _counting_jacobian_fn(robot, calls):
    """The specific-force Jacobian of the robot, recording each call's waypoint count."""

    def fn(robot_, q, qd, qdd):
        assert robot_ is robot
        calls.append(q.shape[0])
        return specific_force_jacobian(robot, q, qd, qdd)

    return fn


@pytest.mark.parametrize("scale", ["probability", "logit"])
def test_a_given_jacobian_fn_serves_values_and_evaluate(robot, make_trajectory, scale):
    q, qd, qdd = make_trajectory(robot, 6, seed=30)
    net = make_net(3, seed=31)
    calls = []
    con = LearnedSuctionConstraint(
        robot, net, 1.5, 0.5, scale=scale, jacobian_fn=_counting_jacobian_fn(robot, calls)
    )
    plain = LearnedSuctionConstraint(robot, net, 1.5, 0.5, scale=scale)
    v, ref = con.values(q, qd, qdd), plain.values(q, qd, qdd)
    assert calls == [6]
    np.testing.assert_allclose(v.value, ref.value, atol=1e-12)
    assert v.labels == tuple(f"suction g_theta waypoint {t}" for t in range(6))
    e = con.evaluate(q, qd, qdd)
    assert calls == [6, 6]
    np.testing.assert_allclose(e.value, ref.value, atol=1e-12)
    np.testing.assert_allclose(e.jacobian, plain.evaluate(q, qd, qdd).jacobian, atol=1e-12)
    assert e.labels == v.labels
