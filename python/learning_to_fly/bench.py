"""Speed of WaypointVectorEnv: env-steps per second on one core with random actions.

    python -m learning_to_fly.bench [--envs 1024] [--secs 5] [--copy] [--disturbances storm]

Pins itself to one CPU. The random actions are drawn up front (64 batches, cycled) so the
figure is the environment's, not numpy's generator's; ``--fresh-actions`` draws every step.
"""

import argparse
import os
import time

import numpy as np

from .envs import WaypointVectorEnv


def measure(num_envs, secs, copy=False, fresh_actions=False, seed=0, disturbances=None):
    env = WaypointVectorEnv(num_envs, copy=copy, disturbances=disturbances)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    bank = rng.random((64, num_envs, 2), dtype=np.float32)
    calls = 0
    started = time.perf_counter()
    deadline = started + secs
    while True:
        for k in range(64):
            actions = rng.random((num_envs, 2), dtype=np.float32) if fresh_actions else bank[k]
            env.step(actions)
        calls += 64
        if time.perf_counter() >= deadline:
            break
    wall = time.perf_counter() - started
    return calls * num_envs / wall, calls, wall


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 64, 1024])
    parser.add_argument("--secs", type=float, default=5.0)
    parser.add_argument("--copy", action="store_true", help="return copies (Gymnasium's default)")
    parser.add_argument("--fresh-actions", action="store_true")
    parser.add_argument("--disturbances", help="a preset (e.g. storm) or a TOML file; default calm")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    for n in args.envs:
        rate, calls, wall = measure(n, args.secs, args.copy, args.fresh_actions,
                                    disturbances=args.disturbances)
        print(f"num_envs {n:>5}: {rate / 1e6:7.2f} M env-steps/s ({calls} calls in {wall:.2f} s, one core,"
              f" copy={args.copy}, fresh_actions={args.fresh_actions},"
              f" disturbances={args.disturbances or 'calm'})")


if __name__ == "__main__":
    main()
