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
