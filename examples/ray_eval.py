"""A playtable evaluation as Ray tasks: one task per shard, then one merge.

Each task runs ``playtable.evaluate(policy, shard=(i, n))`` into its own folder (on a cluster,
a shared filesystem or each node's disk copied back); ``playtable.merge`` then combines them
into the unsharded run: the same ``chains.jsonl`` byte for byte.

    pip install "ray[default]" && python examples/ray_eval.py --shards 4 --chains 1000 --out results

``--address auto`` joins a running cluster; by default Ray starts a local one.
"""

import argparse
import json
from pathlib import Path

import ray

import playtable


@ray.remote(num_cpus=1)
def run_shard(policy: str, scene: str, chains: int, seed: int, shard: int, shards: int, out: str) -> str:
    """One shard of the chain list, on one core (a policy by name runs in Rust)."""
    folder = Path(out) / f"shard-{shard}"
    playtable.evaluate(policy, scene=scene, chains=chains, seed=seed, jobs=1, record="none",
                       out=str(folder), shard=(shard, shards))
    return str(folder)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", default="scripted", help="a policy name as `playtable eval --policy` takes it")
    ap.add_argument("--scene", default="D")
    ap.add_argument("--chains", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--shards", type=int, default=4)
    ap.add_argument("--out", required=True, help="folder for the shards and the merged run (all/)")
    ap.add_argument("--address", default=None, help="Ray cluster to join (default: start a local one)")
    args = ap.parse_args()
    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    try:
        folders = ray.get([
            run_shard.remote(args.policy, args.scene, args.chains, args.seed, i, args.shards, args.out)
            for i in range(args.shards)
        ])
    finally:
        ray.shutdown()
    report = playtable.merge(folders, str(Path(args.out) / "all"))
    print(json.dumps({"avg_len": report["avg_len"], "success_rate": report["success_rate"],
                      "chains": report["chains"], "out": str(Path(args.out) / "all")}))


if __name__ == "__main__":
    main()
