"""The benchmark of ``trainer eval``: 120 s through a target set, scored in hits."""

import json
import os

from . import _core
from ._config import trainer_toml
from .envs import DEFAULT_OBSERVATION


def _target_set(targets, toml):
    if isinstance(targets, bool):
        raise TypeError("targets: expected a seed, a target set or mission file path, or (x, y) pairs")
    if isinstance(targets, int):
        return _core.targets(targets, 200, toml), f"seed {targets}"
    if isinstance(targets, (str, os.PathLike)):
        return _core.read_targets(os.fspath(targets), toml), os.fspath(targets)
    try:
        pairs = [(float(x), float(y)) for x, y in targets]
    except (TypeError, ValueError) as error:
        raise TypeError(f"targets: expected a seed, a target set or mission file path, or (x, y) pairs "
                        f"({error})") from None
    return pairs, "<list>"


def evaluate(policy, targets=101, duration_secs=None, observation=None, trainer_config=None,
             look_ahead=None):
    """Flies ``policy`` through ``targets`` as ``trainer eval --json`` does; returns its dict.

    ``policy``: a policy file path, ``"heuristic"``, or a callable taking the observation
    (float32 array of the ``observation`` features, default ``DEFAULT_OBSERVATION``) and
    returning two thrusts in [0, 1]. ``targets``: an evaluation-set seed (generated as
    ``trainer targets --seed``, 200 targets), a target set or mission file path (what ``trainer
    eval --targets`` reads: an ``x,y`` CSV, a ``.plan``, a ``.waypoints`` file), or (x, y) pairs.
    ``look_ahead``: upcoming targets visible to the policy (``trainer eval --look-ahead``;
    default 8, as the autopilot feeds; 0 the report's setting).
    """
    toml = trainer_toml(trainer_config)
    pairs, label = _target_set(targets, toml)
    if callable(policy):
        names = list(DEFAULT_OBSERVATION if observation is None else observation)
        text = _core.evaluate_callable(policy, names, pairs, label, duration_secs, toml, look_ahead)
    elif isinstance(policy, (str, os.PathLike)):
        if observation is not None:
            raise ValueError("observation: a policy file names its own observation")
        text = _core.evaluate_file(os.fspath(policy), pairs, label, duration_secs, toml, look_ahead)
    else:
        raise TypeError(f"policy: expected a file path, 'heuristic' or a callable, got {type(policy).__name__}")
    return json.loads(text)
