"""Running a sweep's training runs (examples/figure_eight_rl.py, ring_gradients.py,
traffic_aware_distill.py): `run_commands` runs the commands not yet done, `jobs` at a time, each
a separate process, and says when each ends."""
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor


def run_commands(commands, jobs):
    """Runs every (label, argv) of `commands`, `jobs` at a time; raises RuntimeError with the
    failed command's stderr. Prints one line per finished run; returns the seconds it took."""
    print(f"{len(commands)} runs to do, {jobs} at a time", flush=True)
    start = time.time()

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
