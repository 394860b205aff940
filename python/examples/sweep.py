"""Sweeps trainer hyper-parameters and seeds on Ray Tune, scoring on the validation sets.

Each trial runs ``learning_to_fly.train`` (the trainer's own Rust learners, the GIL
released) on its configuration and seed and reports the hits on validation sets 201-203
(never the evaluation sets 101-103 of the results table). At the end: a results table
(``results.csv``, and printed), the best configuration as a trainer TOML (``best.toml``,
``trainer train ... --config best.toml`` reads it) and its policy file (``best.json``).

    python python/examples/sweep.py --algorithm neuro --out sweep-neuro         # this machine
    python python/examples/sweep.py --algorithm neuro --address auto --out ...  # a cluster

On one machine ``ray.init()`` starts a local Ray; ``--address`` joins a running cluster
(``ray start --head`` on one node, ``ray start --address HEAD:6379`` on the others, with
learning_to_fly installed on every node). ``--tiny`` shrinks every budget to seconds (the
test's sweep).
"""

import argparse
import copy
import csv
import json
import os
import sys

import ray
from ray import tune

import learning_to_fly as ltf

# Search spaces over the trainer's TOML tables (`trainer::neuro::NeuroConfig`,
# `trainer::qlearn::QLearnConfig`); `seed` is swept beside them.
SPACES = {
    "neuro": {
        "neuro": {
            "search": "es",
            "candidates": 100,
            "generations": 400,
            "restarts": 2,
            "mutation_start": tune.grid_search([0.05, 0.1]),
            "mutation_end": 0.02,
            "es_learning_rate": tune.grid_search([0.01, 0.03]),
            "hidden_activation": "tanh",
        }
    },
    "qlearn": {
        "qlearn": {
            "episodes": 20000,
            "alpha": tune.grid_search([0.1, 0.3]),
            "gamma": tune.grid_search([0.9, 0.95]),
        }
    },
}

TINY = {
    "neuro": {"candidates": 8, "generations": 2, "restarts": 1, "episode_steps": 300,
              "targets_per_flight": 10, "flights_per_candidate": 1},
    "qlearn": {"episodes": 20, "episode_steps": 500},
}


def shrink(space, algorithm):
    """The same space with every budget cut to seconds."""
    tiny = copy.deepcopy(space)
    tiny[algorithm].update(TINY[algorithm])
    return tiny


def trial(config):
    """One trial: train, then report the validation hits."""
    config = copy.deepcopy(config)
    algorithm = config.pop("algorithm")
    seed = config.pop("seed")
    threads = config.pop("threads")
    result = ltf.train(algorithm, config, seed=seed, threads=threads)
    tune.report({
        "mean_validation_hits": result["mean_validation_hits"],
        "validation_hits": [s["hits"] for s in result["validation"]["sets"]],
        "wall_secs": result["wall_secs"],
        "policy_file": result["policy_file"],
    })


def flatten(tables, prefix=""):
    out = {}
    for key, value in tables.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algorithm", choices=sorted(SPACES), default="neuro")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--out", required=True, help="folder for results.csv, best.toml, best.json")
    parser.add_argument("--address", help="a running Ray cluster (e.g. auto, ray://HEAD:10001)")
    parser.add_argument("--threads", type=int, default=1, help="CPUs (rayon threads) per trial")
    parser.add_argument("--tiny", action="store_true", help="budgets of seconds (tests)")
    parser.add_argument("--ray-temp-dir", help="Ray's session folder (local Ray only)")
    args = parser.parse_args(argv)

    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(_temp_dir=args.ray_temp_dir, include_dashboard=False, log_to_driver=False)

    space = SPACES[args.algorithm]
    if args.tiny:
        space = shrink(space, args.algorithm)
    param_space = dict(space, algorithm=args.algorithm, seed=tune.grid_search(args.seeds),
                       threads=args.threads)
    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": args.threads}),
        param_space=param_space,
        tune_config=tune.TuneConfig(metric="mean_validation_hits", mode="max"),
        run_config=tune.RunConfig(name="sweep", storage_path=os.path.join(out, "ray"), verbose=0),
    )
    results = tuner.fit()
    if results.errors:
        for error in results.errors:
            print(f"trial failed: {error}", file=sys.stderr)
        return 1

    rows = []
    for result in results:
        params = flatten({k: v for k, v in result.config.items() if k not in ("algorithm", "threads")})
        rows.append(dict(params, mean_validation_hits=result.metrics["mean_validation_hits"],
                         validation_hits=" ".join(map(str, result.metrics["validation_hits"])),
                         wall_secs=round(result.metrics["wall_secs"], 1)))
    rows.sort(key=lambda r: -r["mean_validation_hits"])
    columns = list(rows[0])
    with open(os.path.join(out, "results.csv"), "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        writer.writerows(rows)
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    for row in rows:
        print("| " + " | ".join(str(row[c]) for c in columns) + " |")

    best = results.get_best_result()
    tables = {k: v for k, v in best.config.items() if k not in ("algorithm", "seed", "threads")}
    tables[args.algorithm] = dict(tables[args.algorithm], seed=best.config["seed"])
    with open(os.path.join(out, "best.toml"), "w", encoding="utf-8") as f:
        f.write(f"# Best of the sweep: {best.metrics['mean_validation_hits']} mean validation hits\n")
        f.write(ltf.to_toml(tables))
    with open(os.path.join(out, "best.json"), "w", encoding="utf-8") as f:
        f.write(best.metrics["policy_file"])
    print(f"best: {json.dumps(flatten(tables))} -> {out}/best.toml, best.json")
    ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
