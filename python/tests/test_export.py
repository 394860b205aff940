"""export_mlp: files `trainer eval` and the autopilot fly, any topology and SB3 activation."""

import json

import numpy as np
import pytest

import learning_to_fly as ltf
from conftest import target_csv, trainer_eval


def test_the_shipped_network_exported_as_layers_flies_alike(trainer, repo, tmp_path):
    shipped = repo / "policies" / "neural.json"
    net = ltf.load_mlp_layers(shipped)
    assert [w.shape for w, _ in net["layers"]] == [(64, 8), (2, 64)]
    path = ltf.export_mlp(tmp_path / "exported.json", net["layers"],
                          observation=net["observation"],
                          hidden_activation=net["hidden_activation"],
                          output_activation=net["output_activation"],
                          provenance={"algorithm": "re-export of policies/neural.json"})
    text = json.loads(path.read_text())
    assert text["topology"]["layers"] == [8, 64, 2]
    csv = target_csv(tmp_path, 101)
    offline = trainer_eval(trainer, path, csv)
    assert offline["policy_kind"] == "neural"
    assert ltf.evaluate(path, targets=csv) == offline, "Python evaluate = trainer eval"
    original = trainer_eval(trainer, shipped, csv)
    # The same network; only the first layer's sum runs in another order (f32 rounding).
    assert abs(offline["hits"] - original["hits"]) <= 3, (offline["hits"], original["hits"])
    # And it reads back to the same layers.
    again = ltf.load_mlp_layers(path)
    for (w, b), (w2, b2) in zip(net["layers"], again["layers"], strict=False):
        assert np.array_equal(w, w2) and np.array_equal(b, b2)


@pytest.mark.parametrize("hidden", ["tanh", "relu", "leaky_relu", "elu", "silu", "sigmoid", "identity"])
@pytest.mark.parametrize("output", ["clip", "sigmoid", "scaled_tanh"])
def test_any_mlp_round_trips_through_trainer_eval(trainer, tmp_path, hidden, output):
    rng = np.random.default_rng(3)
    observation = ["dx_m", "dy_m", "x_m", "y_m", "velocity_x_mps", "velocity_y_mps",
                   "pitch_rad", "pitch_velocity_radps", "last_thrust_left", "last_thrust_right"]
    widths = [len(observation), 32, 16, 2]
    layers = [(0.3 * rng.standard_normal((o, i)), 0.1 * rng.standard_normal(o))
              for i, o in zip(widths, widths[1:], strict=False)]
    path = ltf.export_mlp(tmp_path / "mlp.json", layers, observation=observation,
                          hidden_activation=hidden, output_activation=output)
    csv = target_csv(tmp_path, 103)
    assert ltf.evaluate(path, targets=csv) == trainer_eval(trainer, path, csv)


def test_normalisation_is_folded_into_the_first_layer(tmp_path):
    rng = np.random.default_rng(1)
    w1, b1 = rng.standard_normal((4, 8)), rng.standard_normal(4)
    w2, b2 = rng.standard_normal((2, 4)), rng.standard_normal(2)
    mean, std = rng.standard_normal(8), 0.5 + rng.random(8)
    path = ltf.export_mlp(tmp_path / "norm.json", [(w1, b1), (w2, b2)], obs_mean=mean, obs_std=std)
    (f1, g1), (f2, g2) = ltf.load_mlp_layers(path)["layers"]
    x = rng.standard_normal(8)
    assert np.allclose(f1 @ x + g1, w1 @ ((x - mean) / std) + b1, atol=1e-5)
    assert np.array_equal(f2, w2.astype(np.float32))


@pytest.mark.parametrize("kwargs, message", [
    ({"layers": []}, "at least one"),
    ({"layers": [(np.zeros((2, 7)), np.zeros(2))]}, "7 inputs, expected 8"),
    ({"layers": [(np.zeros((3, 8)), np.zeros(3))]}, "expected 2 thrusts"),
    ({"layers": [(np.zeros((2, 8)), np.zeros(3))]}, "expected (out, in) and (out,)"),
    ({"layers": [(np.full((2, 8), np.nan), np.zeros(2))]}, "not finite"),
    ({"layers": [(np.zeros((2, 8)), np.zeros(2))], "observation": ["dx_m"] * 7 + ["wind"]}, "wind"),
    ({"layers": [(np.zeros((2, 8)), np.zeros(2))], "hidden_activation": "gelu"}, "gelu"),
    ({"layers": [(np.zeros((2, 8)), np.zeros(2))], "output_activation": "softmax"}, "softmax"),
    ({"layers": [(np.zeros((2, 8)), np.zeros(2))], "provenance": {"seed": "one"}}, "provenance"),
    ({"layers": [(np.zeros((2, 8)), np.zeros(2))], "obs_std": np.zeros(8)}, "std > 0"),
])
def test_bad_exports_are_refused_by_name(tmp_path, kwargs, message):
    with pytest.raises(ValueError) as error:
        ltf.export_mlp(tmp_path / "bad.json", **kwargs)
    assert message in str(error.value)
    assert not (tmp_path / "bad.json").exists()
