"""`evaluate` is `trainer eval`: the same JSON keys and figures, on files and on callables."""

import numpy as np
import pytest

import learning_to_fly as ltf
from conftest import target_csv, trainer_eval


@pytest.mark.parametrize("policy", ["heuristic", "policies/qtable.json", "policies/neural.json"])
def test_evaluate_gives_trainer_evals_json(trainer, repo, tmp_path, policy):
    csv = target_csv(tmp_path, 102)
    path = policy if policy == "heuristic" else str(repo / policy)
    expected = trainer_eval(trainer, path, csv)
    ours = ltf.evaluate(path, targets=csv)
    assert ours == expected
    by_seed = ltf.evaluate(path, targets=102)
    assert by_seed["targets"] == "seed 102"
    assert {k: v for k, v in by_seed.items() if k != "targets"} == {
        k: v for k, v in expected.items() if k != "targets"}


def test_a_mission_file_is_evaluated_as_trainer_eval_places_it(trainer, repo):
    plan = repo / "gcs-scripts" / "demo_mission.plan"
    expected = trainer_eval(trainer, "heuristic", plan)
    assert ltf.evaluate("heuristic", targets=plan) == expected
    assert expected["target_count"] == 8, expected
    assert len(ltf.read_targets(str(repo / "gcs-scripts" / "demo_mission.waypoints"))) == 8
    with pytest.raises(ValueError, match="mission item 1: .* off the 2D plane"):
        ltf.read_targets(str(repo / "tests" / "data" / "qgroundcontrol" / "simple_square.plan"))


def chaser(observation):
    """A hand-made P-D controller on the default observation, as a user would write one."""
    dx, dy, vx, vy, pitch, pitch_rate = observation[:6]
    lift = 0.5 + 0.6 * dy - 0.5 * vy
    turn = 0.3 * (0.4 * dx - 0.3 * vx) - 0.5 * pitch - 0.1 * pitch_rate
    return float(np.clip(lift + turn, 0, 1)), float(np.clip(lift - turn, 0, 1))


def test_a_callable_is_fed_as_the_environment_feeds_an_agent():
    report = ltf.evaluate(chaser, targets=101)
    assert report["policy_kind"] == "python" and report["steps"] == 12000
    env = ltf.WaypointEnv(episode="benchmark", benchmark_seed=101)
    obs, _ = env.reset()
    hits = []
    for step in range(12000):
        obs, _, terminated, truncated, info = env.step(np.array(chaser(obs), dtype=np.float32))
        if info["hit"]:
            hits.append(step)
        if terminated or truncated:
            break
    assert report["hit_steps"] == hits
    assert report["hits"] >= 1, report


def test_a_failing_callable_raises_its_own_error():
    def broken(observation):
        raise RuntimeError("controller fault")

    with pytest.raises(RuntimeError, match="controller fault"):
        ltf.evaluate(broken, targets=101, duration_secs=1.0)
    with pytest.raises(ValueError, match=r"two thrusts in \[0, 1\]"):
        ltf.evaluate(lambda o: (0.5, 1.5), targets=101, duration_secs=1.0)
    with pytest.raises(ValueError, match="sequence of 2"):
        ltf.evaluate(lambda o: "up", targets=101, duration_secs=1.0)
