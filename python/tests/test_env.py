"""The environments: Gymnasium's checker, rendering, autoreset, and bit-for-bit agreement of
WaypointEnv, WaypointVectorEnv and vehicle_sim::step."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import learning_to_fly as ltf

START = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("kwargs", [
    {},
    {"episode": "benchmark"},
    {"observation": ["x_m", "y_m", "distance_m", "dx_m", "dy_m", "pitch_rad"],
     "rewards": {"progress_per_m": 5.0, "out_of_bounds_per_s": 1.0}},
    {"disturbances": "storm"},
    {"episode": "benchmark", "disturbances": {"seed": 4, "wind": {"gust_sigma_mps": 0.2}}},
])
def test_the_registered_env_passes_gymnasiums_checker(kwargs):
    env = gym.make("LearningToFly-v0", **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.observation_space.shape == (len(kwargs.get("observation", ltf.DEFAULT_OBSERVATION)),)


def test_rgb_array_draws_the_drone_and_its_target():
    env = ltf.WaypointEnv(render_mode="rgb_array", render_size=(300, 200))
    env.reset(seed=1)
    image = env.render()
    assert image.shape == (200, 300, 3) and image.dtype == np.uint8
    colours = {tuple(c) for c in image.reshape(-1, 3)}
    assert (220, 40, 40) in colours, "the current target"
    assert (30, 60, 150) in colours, "the drone"
    assert (255, 150, 0) in colours, "the thrusts"
    before = image.copy()
    for _ in range(50):
        env.step(np.array([0.6, 0.6], dtype=np.float32))
    assert not np.array_equal(env.render(), before), "the drone moved"
    assert ltf.WaypointEnv().render() is None


def random_actions(steps, seed=7):
    rng = np.random.default_rng(seed)
    # Near hover, so a long flight stays on screen and passes through targets.
    return (0.5 + 0.08 * rng.standard_normal((steps, 2))).clip(0, 1).astype(np.float32)


def test_single_vector_and_model_step_agree_bit_for_bit():
    actions = random_actions(1500)
    single = ltf.WaypointEnv(episode="benchmark")
    vector = ltf.WaypointVectorEnv(3, episode="benchmark")
    obs, _ = single.reset(seed=5)
    vobs, _ = vector.reset(seed=5)
    state = START
    for a in actions:
        obs, _, term, trunc, _ = single.step(a)
        vobs, _, vterm, vtrunc, _ = vector.step(np.stack([a, a, a]))
        state = ltf.model_step(state, (float(a[0]), float(a[1])))
        assert single.state == state
        for row in range(3):
            assert tuple(vector.states()[row]) == state
            assert np.array_equal(vobs[row], obs)
        assert not term and not vterm.any() and not trunc
    assert single.unwrapped._core.hits == vector.hits()[0]


def test_seeds_reproduce_and_training_targets_are_not_evaluation_sets():
    a, b = ltf.WaypointEnv(), ltf.WaypointEnv()
    oa, _ = a.reset(seed=101)
    ob, _ = b.reset(seed=101)
    assert np.array_equal(oa, ob)
    assert a.target != tuple(ltf.targets(101, 1)[0])
    benchmark = ltf.WaypointEnv(episode="benchmark", benchmark_seed=102)
    benchmark.reset()
    assert benchmark.target == tuple(ltf.targets(102, 1)[0])


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_autoreset_follows_gymnasium(mode):
    env = ltf.WaypointVectorEnv(2, autoreset_mode=mode, episode_steps=5)
    obs, _ = env.reset(seed=0)
    hover = np.full((2, 2), 0.5, dtype=np.float32)
    for _ in range(4):
        _, _, _, truncated, infos = env.step(hover)
        assert not truncated.any() and infos == {}
    last, rewards, _, truncated, infos = env.step(hover)
    assert truncated.all()
    if mode == AutoresetMode.SAME_STEP:
        assert infos["_final_obs"].all()
        assert not np.array_equal(infos["final_obs"], last), "the new episode starts at once"
        assert np.array_equal(last[:, 2:6], np.zeros((2, 4))), "at rest"
    else:
        after, rewards, terminated, truncated, _ = env.step(np.full((2, 2), 7.0, dtype=np.float32))
        assert not truncated.any() and not terminated.any() and (rewards == 0).all(), "reset step ignores actions"
        assert np.array_equal(after[:, 2:6], np.zeros((2, 4)))


def test_copy_false_hands_out_the_arrays_rust_writes():
    env = ltf.WaypointVectorEnv(4, copy=False)
    first, _ = env.reset(seed=0)
    second, *_ = env.step(np.full((4, 2), 0.7, dtype=np.float32))
    assert first is second, "one buffer, written in place"
    copied = ltf.WaypointVectorEnv(4)
    a, _ = copied.reset(seed=0)
    b, *_ = copied.step(np.full((4, 2), 0.7, dtype=np.float32))
    assert a is not b and not np.array_equal(a, b)


def test_make_vec_builds_the_rust_vector_env():
    env = gym.make_vec("LearningToFly-v0", num_envs=8, vectorization_mode="vector_entry_point")
    assert isinstance(env.unwrapped, ltf.WaypointVectorEnv) and env.num_envs == 8
    obs, _ = env.reset(seed=1)
    assert obs.shape == (8, 8) and obs.dtype == np.float32


def test_the_next_target_is_visible_with_look_ahead():
    names = ["dx_m", "dy_m", "next_dx_m", "next_dy_m"]
    seen = ltf.WaypointEnv(observation=names, episode="benchmark", benchmark_seed=101)
    blind = ltf.WaypointEnv(observation=names, episode="benchmark", benchmark_seed=101, look_ahead=0)
    obs, _ = seen.reset()
    first, second = ltf.targets(101, 2)
    assert np.allclose(obs, np.array([*first, *second], dtype=np.float32))
    obs, _ = blind.reset()
    assert np.array_equal(obs[:2], obs[2:]), "without look-ahead the next target is the current one"
    report = ltf.evaluate("heuristic", targets=101, look_ahead=0)
    assert report == ltf.evaluate("heuristic", targets=101), "a policy that does not look ahead"


def test_disturbances_are_drawn_per_episode_seeded_and_reported_in_info():
    env = ltf.WaypointEnv(disturbances="storm")
    vector = ltf.WaypointVectorEnv(2, disturbances="storm")
    _, info = env.reset(seed=5)
    _, vinfo = vector.reset(seed=5)
    drawn = info["disturbance"]
    assert drawn["seed"] == 5 and list(vinfo["disturbance_seed"]) == [5, 6]
    assert drawn["mass_kg"] != 1.0 and drawn["motor_gains"] != (1.0, 1.0)
    for a in random_actions(300):
        obs, _, _, _, info = env.step(a)
        vobs, *_ = vector.step(np.stack([a, a]))
        assert np.array_equal(vobs[0], obs)
        assert tuple(vector.states()[0]) == env.state == info["disturbance"]["true_state"]
    # The sensors report something else than the truth.
    assert tuple(obs[:2]) != tuple(np.float32(v) for v in env.state[:2])
    # The next episode draws anew; the seed brings the first back.
    _, again = env.reset()
    assert again["disturbance"]["seed"] != 5
    assert again["disturbance"]["mass_kg"] != drawn["mass_kg"]
    _, first = env.reset(seed=5)
    assert first["disturbance"]["mass_kg"] == drawn["mass_kg"]
    calm_obs, calm = ltf.WaypointEnv().reset(seed=5)
    assert "disturbance" not in calm


def test_bad_disturbances_are_refused_by_name():
    with pytest.raises(ValueError, match="not a preset: calm, breeze"):
        ltf.WaypointEnv(disturbances="hurricane")
    with pytest.raises(ValueError, match="gust_sigma_mps"):
        ltf.WaypointEnv(disturbances={"wind": {"gust_sigma_mps": -1.0}})
    with pytest.raises(TypeError, match="disturbances"):
        ltf.WaypointVectorEnv(2, disturbances=3)
