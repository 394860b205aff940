"""A TOML writer for trainer configurations (nested tables of numbers, strings, booleans and
lists of them): enough for ``train`` and sweeps, so configs can be Python dicts."""

import json
import math


def _value(key, v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"config field {key!r} = {v}: must be finite")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(key, x) for x in v) + "]"
    raise TypeError(f"config field {key!r}: {type(v).__name__} is not a TOML value")


def to_toml(tables, _prefix=""):
    """``{"neuro": {"search": "es", "rewards": {"hit": 10.0}}}`` -> TOML text."""
    scalars = []
    nested = []
    for key, v in tables.items():
        if isinstance(v, dict):
            nested.append((key, v))
        else:
            scalars.append(f"{key} = {_value(_prefix + key, v)}")
    out = "\n".join(scalars) + ("\n" if scalars else "")
    for key, v in nested:
        name = _prefix + key
        out += f"\n[{name}]\n" + to_toml(v, name + ".")
    return out
