"""Shared fixtures: the clone, the trainer binary (built by scripts/test), shipped policies."""

import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def trainer_binary():
    explicit = os.environ.get("LTF_TRAINER")
    if explicit:
        return pathlib.Path(explicit)
    target = os.environ.get("CARGO_TARGET_DIR", str(REPO / "target"))
    return pathlib.Path(target) / "debug" / "trainer"


@pytest.fixture(scope="session")
def trainer():
    path = trainer_binary()
    if not path.exists():
        pytest.fail(f"{path} is missing: scripts/test builds it (cargo build --bins)")
    return path


@pytest.fixture(scope="session")
def repo():
    return REPO


def trainer_eval(trainer, policy, targets_csv):
    out = subprocess.run(
        [str(trainer), "eval", "--policy", str(policy), "--targets", str(targets_csv), "--json"],
        check=True, capture_output=True, text=True,
    )
    return json.loads(out.stdout)


def target_csv(tmp_path, seed):
    import learning_to_fly as ltf

    path = tmp_path / f"set-{seed}.csv"
    path.write_text("x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in ltf.targets(seed)))
    return path
