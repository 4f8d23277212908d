"""traad-sim scenarios from Python: `run_scenario(path, **overrides)` runs the command-line
simulator (tools/traad_sim.cpp, docs/traad-sim.md) on a scenario file and returns its output as
numpy arrays, so a scenario written for the command line is one call away.

    trace = traad.run_scenario("tests/traad_sim/good/ring_euler.txt", steps=50)
    trace["t"], trace["id"], trace["x"], trace["v"], trace["a"]      # one row per vehicle and step
    summary = traad.run_scenario("ring.txt", output="summary")       # {"mean_speed": …, …}

Keyword arguments become `--set key=value` overrides (any scenario key). The program is
`traad_sim` if given, else $TRAAD_SIM, else <build>/tools/traad-sim next to this package's build
directory (<build>/python/traad/). A failing run raises traad.ScenarioError with traad-sim's
message (the file, the line, the key).
"""
import os
import pathlib
import subprocess
import tempfile

import numpy as np


class ScenarioError(RuntimeError):
    """traad-sim refused the scenario or the run failed; the message is traad-sim's."""


def _find_traad_sim(explicit):
    for candidate in (explicit, os.environ.get("TRAAD_SIM"),
                      pathlib.Path(__file__).resolve().parents[2] / "tools" / "traad-sim"):
        if candidate and pathlib.Path(candidate).is_file():
            return str(candidate)
    raise FileNotFoundError("traad-sim not found: pass traad_sim=PATH or set TRAAD_SIM "
                            "(it is built as <build>/tools/traad-sim)")


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def run_scenario(path, traad_sim=None, initial=None, **overrides):
    """Runs the scenario file `path` (with `initial`: an id,x,v CSV as -i) and returns the trace
    as a dict of arrays t, id, x, v, a, or with output="summary" a dict of the summary values."""
    exe = _find_traad_sim(traad_sim)
    args = [exe, str(path)]
    if initial is not None:
        args += ["-i", str(initial)]
    for key, value in overrides.items():
        args += ["--set", f"{key}={_value(value)}"]
    with tempfile.TemporaryDirectory(prefix="traad_scenario_") as tmp:
        out = pathlib.Path(tmp) / "out.csv"
        done = subprocess.run(args + ["-o", str(out)], capture_output=True, text=True)
        if done.returncode != 0:
            raise ScenarioError(done.stderr.strip() or f"traad-sim exited with status {done.returncode}")
        lines = out.read_text().splitlines()
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:] if line and not line.startswith("#")]
    if header == ["key", "value"]:
        return {k: (float(v) if k not in ("vehicles", "steps") else int(v)) for k, v in rows}
    columns = {name: [r[j] for r in rows] for j, name in enumerate(header)}
    return {name: (np.array(values) if name == "id" else np.array(values, dtype=np.float64))
            for name, values in columns.items()}
