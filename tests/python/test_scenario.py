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
