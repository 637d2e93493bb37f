"""Steps per second of an evaluation driven from Python, against the Rust CLI on the same work.

Both run the first N chains with a policy that holds still while both cameras are rendered and
handed to it every step (the Python policy receives them as numpy arrays; the CLI's `noop`
with `--render always` gets them too and ignores them). The difference is the binding's cost.

    python python/bench.py [--chains 4] [--bin target/release/playtable]
"""

import argparse
import json
import subprocess
import tempfile
import time

import playtable


class Hold:
    needs_images = True

    def reset(self):
        pass

    def step(self, obs, instruction):
        obs["rgb_obs"]["rgb_static"]  # the images are there, as a model would read them
        return [0, 0, 0, 0, 0, 0, 1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--bin", default="target/release/playtable")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        subprocess.run([args.bin, "eval", "--policy", "noop", "--chains", str(args.chains), "--jobs", "1",
                        "--render", "always", "--record", "none", "--out", f"{d}/cli"], check=True, capture_output=True)
        cli_wall = time.perf_counter() - t
        cli = json.load(open(f"{d}/cli/results.json"))
        t = time.perf_counter()
        py = playtable.evaluate(Hold(), chains=args.chains, record="none")
        py_wall = time.perf_counter() - t
    steps = cli["steps"]
    assert py["steps"] == steps
    print(f"{steps} control steps, both cameras rendered every step, one thread")
    print(f"  Rust CLI (noop):     {cli['steps_per_second']:7.1f} steps/s  ({cli_wall:.1f} s with start-up)")
    print(f"  Python (Hold):       {py['steps_per_second']:7.1f} steps/s  ({py_wall:.1f} s)")
    print(f"  binding overhead:    {100 * (cli['steps_per_second'] / py['steps_per_second'] - 1):5.1f} %")


if __name__ == "__main__":
    main()
