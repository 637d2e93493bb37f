"""Steps per second of an evaluation driven from Python, against the Rust CLI on the same work.

Both run the first N chains with a policy that holds still while both cameras are rendered and
handed to it every step (the Python policy receives them as numpy arrays; the CLI's `noop`
with `--render always` gets them too and ignores them). The difference is the binding's cost.

    python python/bench.py [--chains 4] [--bin target/release/playtable]

With ``--vector N``: ``playtable.VectorEnv(N)`` stepped from Python (both cameras, random
actions, batched observations) against ``playtable bench --render --worlds N`` (the same
stepping and one-submission rendering in Rust), in world-steps per second on one thread.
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


def vector(n, steps, binary):
    import re

    import numpy as np

    out = subprocess.run([binary, "bench", "--steps", str(steps), "--render", "--worlds", str(n)],
                         check=True, capture_output=True, text=True).stdout
    rust = float(re.search(r"([0-9.]+) ms per world-step", out).group(1))
    env = playtable.VectorEnv(n, render=True, max_episode_steps=10**9)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(steps, n, 7)).astype(np.float32)
    t = time.perf_counter()
    for a in actions:
        env.step(a)
    py = (time.perf_counter() - t) * 1e3 / (steps * n)
    print(f"{n} worlds, {steps} steps, both cameras rendered every step, one thread")
    print(f"  Rust (playtable bench --worlds {n}): {rust:.3f} ms per world-step ({1e3 / rust:.0f}/s)")
    print(f"  Python VectorEnv.step:              {py:.3f} ms per world-step ({1e3 / py:.0f}/s)")
    print(f"  binding overhead:                   {100 * (py / rust - 1):5.1f} %")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--bin", default="target/release/playtable")
    ap.add_argument("--vector", type=int, metavar="N", help="time VectorEnv(N) against the Rust figure instead")
    ap.add_argument("--steps", type=int, default=300, help="steps of the --vector run")
    args = ap.parse_args()
    if args.vector:
        vector(args.vector, args.steps, args.bin)
        return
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
