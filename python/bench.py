"""Steps per second of an evaluation driven from Python, against the Rust CLI on the same work.

Both run the first N chains with a policy that holds still while both cameras are rendered and
handed to it every step (the Python policy receives them as numpy arrays; the CLI's `noop`
with `--render always` gets them too and ignores them). The difference is the binding's cost.

    python python/bench.py [--chains 4] [--bin target/release/playtable]

With ``--vector N``: ``playtable.VectorEnv(N)`` stepped from Python (both cameras, bench's
worlds and actions, batched observations, every task judged for ``info["completed"]``) against ``playtable
bench --render --worlds N`` (the same stepping and one-submission rendering in Rust, then the
observation vectors, the stability check, a contact snapshot and one task judged), in ms per
world-step on one thread, the two alternating ``--repeat`` times. The middle column does
bench's work through the binding, judging every task from the snapshot where bench judges one.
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


def vector(n, steps, binary, repeat):
    import re

    import numpy as np

    def rust():
        out = subprocess.run([binary, "bench", "--steps", str(steps), "--render", "--worlds", str(n)],
                             check=True, capture_output=True, text=True).stdout
        return float(re.search(r"([0-9.]+) ms per world-step", out).group(1))

    env = playtable.VectorEnv(n, render=True, max_episode_steps=10**9)
    # `bench`'s own worlds and actions (src/cli/bench.rs: world w reset with random layout w,
    # a slow sweep per world, the gripper toggling every 60 steps), so both do the same work.
    f = np.float32
    actions = np.zeros((steps, n, 7))
    for i in range(steps):
        for w in range(n):
            t = f(i) * f(0.05) + f(w)
            grip = 1.0 if ((i + 17 * w) // 60) % 2 == 0 else -1.0
            actions[i, w] = [np.sin(t) * f(0.5), np.cos(t * f(0.7)) * f(0.5), np.sin(t * f(0.3)) * f(0.3),
                             0, 0, f(0.2) * np.cos(t), grip]

    def reset():
        env.reset(seed=0)
        for w in range(n):
            env._vec.reset_random(w, w)

    def python():
        reset()
        t = time.perf_counter()
        for a in actions:
            env.step(a)
        return (time.perf_counter() - t) * 1e3 / (steps * n)

    def binding():
        # What `bench` does, through the binding: step every world and judge it from a
        # contact snapshot (every task, where bench judges one), then render every camera and
        # hand the batched images and state vectors to Python.
        reset()
        vec, all_stepped, tasks = env._vec, [True] * n, ["open_drawer"] * n
        t = time.perf_counter()
        for a in actions:
            vec.step("cartesian_rel", a, all_stepped, tasks)
            vec.robot_obs(), vec.scene_obs(), vec.images()
        return (time.perf_counter() - t) * 1e3 / (steps * n)

    # They alternate, `repeat` times each: a loaded machine drifts by more than the overhead
    # between two runs made a minute apart.
    runs = [(rust(), binding(), python()) for _ in range(repeat)]
    print(f"{n} worlds, {steps} steps, both cameras rendered every step, one thread, {repeat} alternating runs")
    print("  ms per world-step: Rust `bench` | the same work through the binding | VectorEnv.step")
    for r, b, p in runs:
        print(f"  {r:.3f} | {b:.3f} ({100 * (b / r - 1):+5.1f} %) | {p:.3f} ({100 * (p / r - 1):+5.1f} %)")
    r, b, p = (sorted(x)[len(x) // 2] for x in zip(*runs))
    print(f"  medians: Rust {r:.3f} ms ({1e3 / r:.0f}/s); binding {b:.3f} ms, overhead {100 * (b / r - 1):.1f} %; "
          f"VectorEnv.step {p:.3f} ms ({1e3 / p:.0f}/s), {100 * (p / r - 1):.1f} % (it also judges every task)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--bin", default="target/release/playtable")
    ap.add_argument("--vector", type=int, metavar="N", help="time VectorEnv(N) against the Rust figure instead")
    ap.add_argument("--steps", type=int, default=300, help="steps of the --vector run")
    ap.add_argument("--repeat", type=int, default=3, help="alternating runs of the --vector timing")
    args = ap.parse_args()
    if args.vector:
        vector(args.vector, args.steps, args.bin, args.repeat)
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
