"""The trainer's learners from Python: what a sweep runs per trial."""

import json

from . import _core
from ._config import trainer_toml


def train(algorithm, config=None, seed=None, threads=1):
    """Trains ``"qlearn"`` or ``"neuro"`` with a trainer config (a dict of tables such as
    ``{"neuro": {"generations": 50}}``, a TOML path, or None for the defaults).

    Returns a dict: ``policy_file`` (the JSON text to save), ``validation`` (hits on the
    validation sets 201-203, never the evaluation sets), ``mean_validation_hits``,
    ``wall_secs``, ``steps``. ``threads``: rayon threads for this call (neuroevolution's
    candidates run in parallel; Q-learning is sequential).
    """
    text = _core.train(algorithm, trainer_toml(config), seed, int(threads))
    return json.loads(text)
