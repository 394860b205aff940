"""Bad input is a Python exception naming what is wrong, never a crash or a Rust panic."""

import numpy as np
import pytest

import learning_to_fly as ltf


@pytest.mark.parametrize("action, message", [
    (np.array([0.5, 0.5, 0.5], dtype=np.float32), r"shape \(3,\)"),
    (np.array([[0.5, 0.5]], dtype=np.float32), r"shape \(1, 2\)"),
    (np.array(["a", "b"]), "dtype"),
    (np.array([True, False]), "dtype"),
    (np.array([np.nan, 0.5], dtype=np.float32), r"\[0, 1\]"),
    (np.array([0.5, 1.5]), r"\[0, 1\]"),
    (np.array([-0.01, 0.5]), r"\[0, 1\]"),
    (None, "dtype"),
])
def test_bad_actions(action, message):
    env = ltf.WaypointEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    assert env.unwrapped._core.steps == 0


def test_bad_vector_actions_move_no_environment():
    env = ltf.WaypointVectorEnv(3)
    env.reset(seed=0)
    before = env.states().copy()
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        env.step(np.full((2, 2), 0.5))
    bad = np.full((3, 2), 0.5)
    bad[2, 1] = np.inf
    with pytest.raises(ValueError, match="action 2"):
        env.step(bad)
    assert np.array_equal(env.states(), before)


@pytest.mark.parametrize("kwargs, error, message", [
    ({"observation": ["dx_m", "altitude"]}, ValueError, "altitude"),
    ({"observation": []}, ValueError, "observation"),
    ({"observation": [3]}, TypeError, "feature names"),
    ({"rewards": {"bonus": 1.0}}, ValueError, "bonus"),
    ({"rewards": {"hit": float("nan")}}, ValueError, "rewards.hit"),
    ({"episode": "forever"}, ValueError, "forever"),
    ({"episode_steps": 0}, ValueError, "episode_steps"),
    ({"trainer_config": {"model": {"mass_kg": -1.0}}}, ValueError, "mass"),
    ({"trainer_config": {"model": {"wind": 1.0}}}, ValueError, "wind"),
    ({"trainer_config": 5}, TypeError, "trainer_config"),
    ({"render_mode": "human"}, ValueError, "rgb_array"),
])
def test_bad_configs(kwargs, error, message):
    with pytest.raises(error, match=message):
        ltf.WaypointEnv(**kwargs)


def test_bad_seeds_and_sizes():
    with pytest.raises(ValueError, match="seed"):
        ltf.WaypointEnv().reset(seed=-1)
    with pytest.raises(ValueError, match="num_envs"):
        ltf.WaypointVectorEnv(0)
    env = ltf.WaypointEnv(render_mode="rgb_array", render_size=(5, 5))
    env.reset()
    with pytest.raises(ValueError, match="render size"):
        env.render()


def test_broken_policy_files_and_targets(tmp_path, repo):
    good = (repo / "policies" / "neural.json").read_text()
    broken = tmp_path / "broken.json"
    for text, message in [
        (good[: len(good) // 2], "EOF"),
        (good.replace('"neural"', '"lookup"', 1), "lookup"),
        (good.replace('"hidden": 64', '"hidden": 63', 1), "parameters"),
    ]:
        broken.write_text(text)
        with pytest.raises(ValueError, match=message) as caught:
            ltf.evaluate(broken, targets=101)
        assert "broken.json" in str(caught.value)
    with pytest.raises(ValueError, match="no-such.json"):
        ltf.evaluate(tmp_path / "no-such.json", targets=101)
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("x,y\n0.1,zero\n")
    with pytest.raises(ValueError, match="bad.csv"):
        ltf.evaluate("heuristic", targets=bad_csv)
    with pytest.raises(ValueError, match="not finite"):
        ltf.evaluate("heuristic", targets=[(0.1, float("nan"))])
    with pytest.raises(ValueError, match="duration_secs"):
        ltf.evaluate("heuristic", targets=101, duration_secs=-1)
    with pytest.raises(ValueError, match="algorithm"):
        ltf.train("sarsa")
    with pytest.raises(ValueError, match="episodes"):
        ltf.train("qlearn", {"qlearn": {"episodes": 0}})
