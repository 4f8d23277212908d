"""traad.Simulation from numpy: every (model, integrator) the package offers, the step Jacobian
(dense and sparse agree, and match central differences of `step`), rollout gradients against
central differences of the rollout, and bad input."""
import numpy as np
import pytest

import traad

COMBINATIONS = [("idm", "euler"), ("idm", "semi_implicit_euler"), ("idm", "ballistic"), ("idm", "rk4"),
                ("sumo_idm", "sumo"), ("krauss", "map"), ("newell", "map")]


def ring_state(n=12, length=200.0, speed=6.0):
    x = (n - 1 - np.arange(n)) * length / n + 0.7 * np.sin(1.3 * np.arange(n))
    v = speed + 0.4 * np.cos(0.7 * np.arange(n))
    return x, v


@pytest.mark.parametrize("model,integrator", COMBINATIONS)
@pytest.mark.parametrize("road", ["ring", "lane"])
def test_every_combination_steps(model, integrator, road):
    sim = traad.Simulation(road, length=200.0 if road == "ring" else None, model=model, integrator=integrator)
    x, v = ring_state()
    x2, v2 = sim.step(x, v)
    assert x2.shape == x.shape and np.all(np.isfinite(x2)) and np.all(v2 >= 0)
    assert np.all(x2 >= x)  # nobody drives backwards
    xs, vs, gx, gv, gtheta = sim.rollout(x, v, 20, np.zeros_like(x), np.ones_like(v))
    assert xs.shape == (21, x.size) and gtheta.shape == (len(sim.parameter_names),)
    np.testing.assert_array_equal(xs[1], x2)


@pytest.mark.parametrize("model,integrator", [c for c in COMBINATIONS if c[1] != "rk4"])
def test_step_jacobian_dense_sparse_and_finite_differences(model, integrator):
    sim = traad.Simulation("ring", length=200.0, model=model, integrator=integrator)
    x, v = ring_state()
    _, _, dense = sim.jacobian(x, v)
    _, _, (rows, cols, values) = sim.jacobian(x, v, sparse=True)
    rebuilt = np.zeros_like(dense)
    np.add.at(rebuilt, (rows, cols), values)
    np.testing.assert_array_equal(rebuilt, dense)
    # Central differences of step(), in the interleaved order [x1 v1 … xN vN].
    q = np.empty(2 * x.size)
    q[0::2], q[1::2] = x, v
    h = 1e-6
    fd = np.empty_like(dense)
    for j in range(q.size):
        plus, minus = q.copy(), q.copy()
        plus[j] += h
        minus[j] -= h
        xp, vp = sim.step(plus[0::2], plus[1::2])
        xm, vm = sim.step(minus[0::2], minus[1::2])
        fd[0::2, j], fd[1::2, j] = (xp - xm) / (2 * h), (vp - vm) / (2 * h)
    np.testing.assert_allclose(dense, fd, atol=1e-6)
    assert np.abs(dense).max() > 0.5


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_rollout_gradient_matches_central_differences(integrator):
    sim = traad.Simulation("ring", length=200.0, model="idm", integrator=integrator)
    x, v = ring_state()
    steps = 30
    wx, wv = np.zeros_like(x), np.ones_like(v) / x.size  # φ = mean final speed

    def phi(x0, v0, parameters=None):
        s = traad.Simulation("ring", length=200.0, model="idm", integrator=integrator, parameters=parameters or {})
        xs, vs, *_ = s.rollout(x0, v0, steps, wx, wv)
        return float(vs[-1] @ wv)

    _, _, gx, gv, gtheta = sim.rollout(x, v, steps, wx, wv)
    h = 1e-6
    for i in (0, 5):
        e = np.zeros_like(x)
        e[i] = h
        assert abs((phi(x + e, v) - phi(x - e, v)) / (2 * h) - gx[i]) <= 1e-6
        assert abs((phi(x, v + e) - phi(x, v - e)) / (2 * h) - gv[i]) <= 1e-6
    k = sim.parameter_names.index("desired_speed")
    fd = (phi(x, v, {"desired_speed": 30.0 + h}) - phi(x, v, {"desired_speed": 30.0 - h})) / (2 * h)
    assert abs(fd - gtheta[k]) <= 1e-6 * max(1.0, abs(fd))
    assert abs(gtheta[k]) > 0


def test_bad_input_raises_value_errors_with_the_cpp_message():
    x, v = ring_state()
    with pytest.raises(ValueError, match="model = 'gipps'"):
        traad.Simulation("ring", length=200.0, model="gipps")
    with pytest.raises(ValueError, match="integrator = 'euler' with model = krauss"):
        traad.Simulation("ring", length=200.0, model="krauss", integrator="euler")
    with pytest.raises(ValueError, match="needs length"):
        traad.Simulation("ring")
    with pytest.raises(ValueError, match="unknown key 'v0'"):
        traad.Simulation("ring", length=200.0, parameters={"v0": 20.0})
    with pytest.raises(ValueError, match="desired_speed"):
        traad.Simulation("ring", length=200.0, parameters={"desired_speed": -1.0})
    sim = traad.Simulation("ring", length=200.0)
    with pytest.raises(ValueError, match="as many as x"):
        sim.step(x, v[:-1])
    with pytest.raises(ValueError, match="gap"):
        sim.step(np.array([10.0, 9.0]), np.array([1.0, 1.0]))  # overlapping vehicles
    with pytest.raises(ValueError, match="multi-stage"):
        traad.Simulation("ring", length=200.0, integrator="rk4").jacobian(x, v)
    with pytest.raises(traad.CollisionError):
        traad.Simulation("lane", model="idm").rollout(np.array([10.0, 4.0]), np.array([0.0, 30.0]), 50,
                                                      np.zeros(2), np.zeros(2))
