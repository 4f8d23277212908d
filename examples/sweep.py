"""Running a sweep's training runs (examples/figure_eight_rl.py, ring_gradients.py,
traffic_aware_distill.py): `run_commands` runs the commands not yet done, `jobs` at a time, each
a separate process, and says when each ends. With `mpi` = K > 0 it writes them as a sweep file
and runs `mpirun -n K traad-sweep` on it instead (tools/traad_sweep.cpp, docs/mpi.md): the same
runs and outputs, handed out to K ranks, which may sit on other machines of an MPI job."""
import os
import re
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def add_mpi_arguments(parser):
    """--mpi K and --sweep-bin, for the scripts that call `run_commands`."""
    parser.add_argument("--mpi", type=int, default=0, metavar="K",
                        help="run the sweep as `mpirun -n K traad-sweep` (docs/mpi.md) instead of --jobs processes")
    parser.add_argument("--sweep-bin", default=os.path.join(ROOT, "build", "release", "tools", "traad-sweep"),
                        help="traad-sweep (built with traad::mpi)")
    parser.add_argument("--mpirun", default="mpirun", help="the MPI launcher (and its flags, space-separated)")


def quote(field):
    return '"' + field.replace("\\", "\\\\").replace('"', '\\"') + '"' if re.search(r'[\s"#\\]', field) or not field else field


def write_sweep_file(commands, path):
    """Writes (label, argv) commands as a traad-sweep file (one run a line: id, '-', argv)."""
    with open(path, "w") as f:
        f.write("# written by examples/sweep.py: <id> <done> <program> [arguments...]\n")
        for label, argv in commands:
            f.write(" ".join([re.sub(r"[^A-Za-z0-9_.=+-]", "_", label), "-"] + [quote(a) for a in argv]) + "\n")


def mpirun_command(mpi, sweep_bin, sweep_file, mpirun="mpirun"):
    """The launcher's command line; OpenMPI's gets --oversubscribe (more ranks than cores) and,
    as root, --allow-run-as-root."""
    launcher = mpirun.split()
    version = subprocess.run(launcher[:1] + ["--version"], capture_output=True, text=True).stdout
    if "Open MPI" in version or "OpenRTE" in version:
        launcher += ["--oversubscribe"] + (["--allow-run-as-root"] if os.geteuid() == 0 else [])
    return launcher + ["-n", str(mpi), sweep_bin, sweep_file]


def run_commands(commands, jobs, mpi=0, sweep_bin=None, sweep_file=None, mpirun="mpirun"):
    """Runs every (label, argv) of `commands`, `jobs` at a time (or on `mpi` MPI ranks through
    traad-sweep, whose sweep file is `sweep_file`, a temporary one by default); raises
    RuntimeError with the failed command's stderr. Prints one line per finished run; returns the
    seconds it took."""
    start = time.time()
    if mpi > 0:
        if not commands:
            print("0 runs to do", flush=True)
            return 0.0
        sweep_file = sweep_file or tempfile.mkstemp(prefix="traad-sweep-", suffix=".txt")[1]
        write_sweep_file(commands, sweep_file)
        argv = mpirun_command(mpi, sweep_bin, sweep_file, mpirun)
        print(f"{len(commands)} runs to do on {mpi} MPI ranks: {' '.join(argv)}", flush=True)
        if subprocess.run(argv).returncode != 0:
            raise RuntimeError(f"{' '.join(argv)} failed (the runs' stderr: {sweep_file}.logs/)")
    else:
        print(f"{len(commands)} runs to do, {jobs} at a time", flush=True)

        def one(command):
            label, argv = command
            done = subprocess.run(argv, capture_output=True, text=True)
            if done.returncode != 0:
                raise RuntimeError(f"{' '.join(argv)} failed:\n{done.stderr}")
            print(f"[{time.time() - start:6.0f} s] {label}", flush=True)

        with ThreadPoolExecutor(max_workers=jobs) as pool:
            list(pool.map(one, commands))
    seconds = time.time() - start
    print(f"sweep took {seconds:.0f} s", flush=True)
    return seconds
