"""learning_to_fly: Gymnasium environments on the learning-to-fly drone model.

Every step is the Rust model's (``vehicle_sim::step``); nothing here simulates in Python.

- ``WaypointEnv`` (registered as ``LearningToFly-v0``) and ``WaypointVectorEnv``: the seed's
  drone chasing targets, observation named by the features policy files use.
- ``evaluate``: the benchmark of ``trainer eval`` on a policy file or a Python callable;
  ``read_targets`` the target files it reads (target sets, QGroundControl plans, WPL files).
- ``export_mlp``: a neural policy file from layer weights, flown by the autopilot.
- ``train``: the trainer's learners (Q-learning, neuroevolution) from Python, for sweeps.
"""

import gymnasium

from . import _core
from ._toml import to_toml
from .envs import DEFAULT_OBSERVATION, WaypointEnv, WaypointVectorEnv
from .evaluate import evaluate
from .export import export_mlp, load_mlp_layers
from .train import train

__version__ = _core.VERSION
OBSERVATION_NAMES = tuple(_core.observation_names())

__all__ = [
    "DEFAULT_OBSERVATION",
    "OBSERVATION_NAMES",
    "WaypointEnv",
    "WaypointVectorEnv",
    "evaluate",
    "export_mlp",
    "load_mlp_layers",
    "model_step",
    "read_targets",
    "targets",
    "to_toml",
    "train",
]


def model_step(state, thrusts, trainer_config=None):
    """``vehicle_sim::step`` itself: the six-value state after one step with two thrusts."""
    from ._config import trainer_toml

    return tuple(_core.model_step(list(state), tuple(thrusts), trainer_toml(trainer_config)))


def targets(seed, count=200, trainer_config=None):
    """The generated target set of ``trainer targets --seed SEED``, as (x, y) pairs."""
    from ._config import trainer_toml

    return _core.targets(int(seed), int(count), trainer_toml(trainer_config))


def read_targets(path, trainer_config=None):
    """The targets of a file as (x, y) pairs, as ``trainer eval --targets`` reads it: an
    ``x,y`` CSV, or a mission file (``.plan``, ``.waypoints``, ``lat,lon,alt`` CSV) whose
    waypoints are placed on the plane as the autopilot places them."""
    import os

    from ._config import trainer_toml

    return _core.read_targets(os.fspath(path), trainer_toml(trainer_config))


if "LearningToFly-v0" not in gymnasium.registry:
    gymnasium.register(
        id="LearningToFly-v0",
        entry_point="learning_to_fly.envs:WaypointEnv",
        vector_entry_point="learning_to_fly.envs:WaypointVectorEnv",
    )
