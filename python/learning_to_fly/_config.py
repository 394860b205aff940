"""The trainer configuration as the Rust side takes it: TOML text."""

import os


def trainer_toml(trainer_config):
    """None (the seed's model and world), a path to a trainer TOML file, or a dict of tables."""
    if trainer_config is None:
        return None
    if isinstance(trainer_config, dict):
        from ._toml import to_toml

        return to_toml(trainer_config)
    if isinstance(trainer_config, (str, os.PathLike)):
        with open(trainer_config, encoding="utf-8") as f:
            return f.read()
    raise TypeError(
        f"trainer_config: expected None, a TOML file path or a dict, got {type(trainer_config).__name__}"
    )


def disturbances_arg(disturbances):
    """None (calm, or the trainer config's [disturbances]), a preset name ("calm", "breeze",
    "gusty", "noisy", "sluggish", "heavy", "storm"), a path to a TOML file of the table's
    fields (ending in ``.toml``), or a dict of them (``{"seed": 3, "wind": {"mean_x_mps":
    0.1}}``): a preset name or TOML text for the Rust side."""
    if disturbances is None:
        return None
    if isinstance(disturbances, dict):
        from ._toml import to_toml

        return to_toml(disturbances)
    if isinstance(disturbances, os.PathLike) or (
        isinstance(disturbances, str) and disturbances.endswith(".toml")
    ):
        with open(disturbances, encoding="utf-8") as f:
            return f.read()
    if isinstance(disturbances, str):
        return disturbances
    raise TypeError(
        "disturbances: expected None, a preset name, a TOML file path or a dict, got "
        f"{type(disturbances).__name__}"
    )
