"""traad.run_scenario: a traad-sim scenario file from Python (needs the traad-sim program; CTest
passes TRAAD_SIM)."""
import os
import pathlib

import numpy as np
import pytest

import traad

GOOD = pathlib.Path(__file__).resolve().parents[1] / "traad_sim" / "good"
needs_traad_sim = pytest.mark.skipif(not os.environ.get("TRAAD_SIM"), reason="TRAAD_SIM not set")


@needs_traad_sim
def test_trace_and_overrides():
    trace = traad.run_scenario(GOOD / "ring_euler.txt", steps=10)
    assert set(trace) == {"t", "id", "x", "v", "a"}
    assert trace["x"].size == 22 * 11  # 22 vehicles, states 0 … 10
    np.testing.assert_allclose(np.unique(trace["t"]), 0.1 * np.arange(11), atol=1e-12)
    assert np.all(trace["v"] >= 0)
    longer = traad.run_scenario(GOOD / "ring_euler.txt", steps=20)
    np.testing.assert_array_equal(longer["x"][: trace["x"].size], trace["x"])  # the same run, continued


@needs_traad_sim
def test_summary():
    summary = traad.run_scenario(GOOD / "ring_euler.txt", output="summary")
    assert summary["vehicles"] == 22 and summary["steps"] == 200
    assert 0 < summary["mean_speed"] < 30


@needs_traad_sim
def test_errors_carry_traad_sims_message(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("road = ring\nlength = 260\ndt = -0.1\n")
    with pytest.raises(traad.ScenarioError, match="dt"):
        traad.run_scenario(bad)
    with pytest.raises(traad.ScenarioError, match="steps"):
        traad.run_scenario(GOOD / "ring_euler.txt", steps=-3)


@needs_traad_sim
def test_simulation_from_python_equals_traad_sim_bit_for_bit(tmp_path):
    """The same ring through traad.Simulation (the extension) and the traad-sim program."""
    n, length = 10, 200.0
    x = (n - 1 - np.arange(n)) * length / n + 0.3 * np.sin(np.arange(n))
    v = 4.0 + 0.5 * np.cos(np.arange(n))
    (tmp_path / "state.csv").write_text("id,x,v\n" + "".join(f"v{i},{x[i]!r},{v[i]!r}\n" for i in range(n)))
    (tmp_path / "ring.txt").write_text("road = ring\nlength = 200\nmodel = idm\npreset = flow\nintegrator = euler\n"
                                       "dt = 0.1\nsteps = 50\ninitial = state.csv\n")
    trace = traad.run_scenario(tmp_path / "ring.txt")
    sim = traad.Simulation("ring", length=length, model="idm", integrator="euler", dt=0.1)
    xs, vs, *_ = sim.rollout(x, v, 50, np.zeros(n), np.zeros(n))
    order = np.argsort([int(name[1:]) for name in trace["id"][:n]])
    for k in range(51):
        rows = slice(k * n, (k + 1) * n)
        np.testing.assert_array_equal(trace["x"][rows][order], xs[k])
        np.testing.assert_array_equal(trace["v"][rows][order], vs[k])
