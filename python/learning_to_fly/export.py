"""Neural policy files from layer weights: what the autopilot and ``trainer eval`` fly."""

import json
import os

import numpy as np

from . import _core
from .envs import DEFAULT_OBSERVATION

HIDDEN_ACTIVATIONS = ("tanh", "relu", "leaky_relu", "elu", "silu", "sigmoid", "identity")
OUTPUT_ACTIVATIONS = ("clip", "sigmoid", "scaled_tanh")


def export_mlp(path, layers, observation=None, hidden_activation="tanh",
               output_activation="clip", obs_mean=None, obs_std=None, provenance=None):
    """Writes an MLP as a neural policy file at ``path`` (atomically); returns the path.

    ``layers``: ``[(weight, bias), ...]`` from the inputs to the two thrusts, each weight of
    shape (out, in) as ``torch.nn.Linear.weight``. ``hidden_activation`` is applied after
    every layer but the last; ``output_activation`` turns the last layer into thrusts:
    ``"clip"`` (to [0, 1], what SB3's PPO ``predict`` does on a Box(0, 1) action space),
    ``"sigmoid"`` or ``"scaled_tanh"`` ((tanh + 1) / 2, squashed policies such as SAC).
    ``obs_mean``/``obs_std`` (e.g. from ``VecNormalize``) are folded into the first layer, so
    the file reads raw observations. ``provenance``: fields of the file's provenance
    (``algorithm``, ``seed``, ``hyperparameters``, ``training_wall_secs``,
    ``training_steps``, ...).
    """
    names = list(DEFAULT_OBSERVATION if observation is None else observation)
    if hidden_activation not in HIDDEN_ACTIVATIONS:
        raise ValueError(f"hidden_activation {hidden_activation!r}: expected one of {HIDDEN_ACTIVATIONS}")
    if output_activation not in OUTPUT_ACTIVATIONS:
        raise ValueError(f"output_activation {output_activation!r}: expected one of {OUTPUT_ACTIVATIONS}")
    if not layers:
        raise ValueError("layers: at least one (weight, bias) pair")
    weights, biases = [], []
    for index, layer in enumerate(layers):
        try:
            weight, bias = layer
        except (TypeError, ValueError):
            raise ValueError(f"layers[{index}]: expected a (weight, bias) pair") from None
        weight = np.asarray(weight, dtype=np.float64)
        bias = np.asarray(bias, dtype=np.float64)
        if weight.ndim != 2 or bias.shape != (weight.shape[0],):
            raise ValueError(
                f"layers[{index}]: weight {weight.shape} and bias {bias.shape}: expected (out, in) and (out,)"
            )
        expected_in = len(names) if index == 0 else weights[-1].shape[0]
        if weight.shape[1] != expected_in:
            raise ValueError(f"layers[{index}]: {weight.shape[1]} inputs, expected {expected_in}")
        weights.append(weight)
        biases.append(bias)
    if weights[-1].shape[0] != 2:
        raise ValueError(f"layers[-1]: {weights[-1].shape[0]} outputs, expected 2 thrusts")
    if obs_mean is not None or obs_std is not None:
        mean = np.zeros(len(names)) if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)
        std = np.ones(len(names)) if obs_std is None else np.asarray(obs_std, dtype=np.float64)
        if mean.shape != (len(names),) or std.shape != (len(names),) or np.any(std <= 0):
            raise ValueError(f"obs_mean/obs_std: expected {len(names)} values, std > 0")
        # W (x - m) / s + b = (W / s) x + (b - W (m / s))
        biases[0] = biases[0] - weights[0] @ (mean / std)
        weights[0] = weights[0] / std
    parameters = []
    for weight, bias in zip(weights, biases, strict=False):
        parameters.extend(weight.reshape(-1).tolist())
        parameters.extend(bias.tolist())
    widths = [len(names)] + [w.shape[0] for w in weights]
    fields = {
        "algorithm": "external",
        "seed": 0,
        "hyperparameters": {},
        "git_revision": None,
        "training_wall_secs": 0.0,
        "training_steps": 0,
        "created_by": f"learning_to_fly.export_mlp {_core.VERSION}",
        "benchmark": None,
    }
    fields.update(provenance or {})
    _core.write_mlp(os.fspath(path), widths, parameters, names, hidden_activation,
                    output_activation, json.dumps(fields))
    return path


def load_mlp_layers(path):
    """The layers of a neural policy file, PyTorch-style: a dict with ``layers``
    (``[(weight (out, in), bias (out,)), ...]``), ``observation``, ``hidden_activation`` and
    ``output_activation``: what ``export_mlp`` takes, e.g. to fine-tune the shipped network
    in PyTorch. Reads both forms (the trainer's one hidden layer, and any MLP)."""
    with open(path, encoding="utf-8") as f:
        file = json.load(f)
    if file.get("kind") != "neural":
        raise ValueError(f"{os.fspath(path)}: kind {file.get('kind')!r}, expected 'neural'")
    topology = file["topology"]
    p = np.asarray(file["parameters"], dtype=np.float32)
    if "layers" in topology:
        widths = topology["layers"]
        layers, at = [], 0
        for n_in, n_out in zip(widths, widths[1:], strict=False):
            weight = p[at:at + n_out * n_in].reshape(n_out, n_in)
            at += n_out * n_in
            layers.append((weight, p[at:at + n_out]))
            at += n_out
    else:
        n_in, h, n_out = topology["inputs"], topology["hidden"], topology["outputs"]
        w1 = p[:n_in * h].reshape(n_in, h).T  # stored input-major
        b1 = p[n_in * h:(n_in + 1) * h]
        w2 = p[(n_in + 1) * h:(n_in + 1) * h + n_out * h].reshape(n_out, h)
        b2 = p[(n_in + 1) * h + n_out * h:]
        layers = [(w1, b1), (w2, b2)]
    return {
        "layers": layers,
        "observation": list(file["observation"]),
        "hidden_activation": topology.get("hidden_activation", "sigmoid"),
        "output_activation": file["output_activation"],
    }
