"""Gymnasium environments: the seed's drone chasing targets, stepped by the Rust model.

Observation: float32 values of the named features (``observation=``; default the report
network's eight inputs, ``DEFAULT_OBSERVATION``), the same names a neural policy file lists, so
an agent trained here is fed the same numbers by ``trainer eval`` and the autopilot.
``last_thrust_*`` are the agent's own last action (hover, 0.5, after a reset).
Action: ``Box(0, 1, (2,), float32)``, the left and right thrusts.
Reward per step (``rewards=``, defaults as the trainer's neuroevolution fitness):
``hit`` per target hit (10), ``-distance_per_m_s * distance * dt`` (1), ``progress_per_m *``
distance closed (0), ``-out_of_bounds_per_s * dt`` off screen (0), ``-divergence`` once (100).
``look_ahead`` (8) upcoming targets are visible to the ``next_dx_m``, ``next_dy_m`` features
(and ``next2_*``, ``next3_*``: two and three after the current one), as ``trainer eval`` and
the autopilot feed them (0: the current target only, the report's).
Episode: ``episode="training"``: ``episode_steps`` (6,000 = 60 s) on fresh targets of the
training stream of the reset seed (never an evaluation set); ``episode="benchmark"``: the
120 s flight through evaluation set ``benchmark_seed`` (101). Terminated when the drone
diverges (farther than ``divergence_radius_m`` = 10 m, or not finite); truncated at the end.
"""

import json
import math

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from ._config import disturbances_arg, trainer_toml

# The report network's eight inputs (policy::neural::INPUT_NAMES).
DEFAULT_OBSERVATION = tuple(_core.default_observation())

_REWARD_KEYS = ("hit", "distance_per_m_s", "progress_per_m", "out_of_bounds_per_s", "divergence")


def _config_json(observation, episode, episode_steps, targets_per_episode, benchmark_seed,
                 divergence_radius_m, rewards, look_ahead=8):
    observation = list(DEFAULT_OBSERVATION if observation is None else observation)
    if not all(isinstance(name, str) for name in observation):
        raise TypeError("observation: expected a list of feature names (str)")
    rewards = dict(rewards or {})
    unknown = sorted(set(rewards) - set(_REWARD_KEYS))
    if unknown:
        raise ValueError(f"rewards: unknown term(s) {unknown} (known: {list(_REWARD_KEYS)})")
    if episode not in ("training", "benchmark"):
        raise ValueError(f"episode {episode!r}: expected 'training' or 'benchmark'")
    for key, value in rewards.items():
        if not math.isfinite(float(value)):
            raise ValueError(f"field `rewards.{key}` = {value}: must be finite")
    if not math.isfinite(float(divergence_radius_m)):
        raise ValueError(f"divergence_radius_m = {divergence_radius_m}: must be finite")
    config = {
        "observation": observation,
        "episode": episode,
        "episode_steps": int(episode_steps),
        "targets_per_episode": int(targets_per_episode),
        "benchmark_seed": int(benchmark_seed),
        "divergence_radius_m": float(divergence_radius_m),
        "rewards": {k: float(v) for k, v in rewards.items()},
        "look_ahead": int(look_ahead),
    }
    return json.dumps(config), len(observation)


def _as_actions(action, shape):
    a = np.asarray(action)
    if a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.number):
        raise ValueError(f"action dtype {a.dtype}: expected floating-point thrusts")
    if a.shape != shape:
        raise ValueError(f"action shape {a.shape}: expected {shape}")
    return np.ascontiguousarray(a, dtype=np.float32)


class WaypointEnv(gym.Env):
    """The drone chasing targets, one Rust model step per ``step``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, render_mode=None, observation=None, episode="training",
                 episode_steps=6000, targets_per_episode=100, benchmark_seed=101,
                 divergence_radius_m=10.0, rewards=None, trainer_config=None,
                 render_size=(600, 400), look_ahead=8, disturbances=None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: only 'rgb_array' is supported")
        config, n = _config_json(observation, episode, episode_steps, targets_per_episode,
                                 benchmark_seed, divergence_radius_m, rewards, look_ahead)
        self._core = _core.Env(config, trainer_toml(trainer_config),
                               disturbances_arg(disturbances))
        self.observation_names = tuple(self._core.observation_names)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)
        self.action_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
        self.render_mode = render_mode
        self.render_size = tuple(render_size)
        self._obs = np.zeros(n, dtype=np.float32)

    def _info(self, hit=False):
        info = {"hits": self._core.hits, "steps": self._core.steps, "hit": hit}
        drawn = self._core.disturbance
        if drawn is not None:
            seed, (mass, drag, arm), gains, wind, truth = drawn
            info["disturbance"] = {
                "seed": seed, "mass_kg": mass, "linear_drag_per_s": drag,
                "turning_constant_m": arm, "motor_gains": tuple(gains),
                "wind_mps": tuple(wind), "true_state": tuple(truth),
            }
        return info

    def reset(self, *, seed=None, options=None):
        if seed is not None and not (isinstance(seed, (int, np.integer)) and seed >= 0):
            raise ValueError(f"seed {seed!r}: expected a non-negative integer")
        super().reset(seed=seed)
        self._core.reset(self._obs, None if seed is None else int(seed))
        return self._obs.copy(), self._info()

    def step(self, action):
        a = _as_actions(action, (2,))
        reward, terminated, truncated, hit = self._core.step(a, self._obs)
        return self._obs.copy(), reward, terminated, truncated, self._info(hit)

    @property
    def state(self):
        """The model state (x_m, y_m, velocity_x_mps, velocity_y_mps, pitch_rad, pitch_velocity_radps)."""
        return tuple(self._core.state)

    @property
    def target(self):
        return self._core.target

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        width, height = self.render_size
        return self._core.render(int(width), int(height))


class WaypointVectorEnv(VectorEnv):
    """``num_envs`` environments stepped together in Rust, the GIL released.

    The Rust side writes into this object's numpy arrays (no copies across the boundary);
    ``copy=True`` (Gymnasium's default) returns copies of them, ``copy=False`` the arrays
    themselves, overwritten by the next step. Autoreset follows Gymnasium 1.x:
    ``AutoresetMode.NEXT_STEP`` (default; the step after an episode ends resets that
    environment, ignores its action and returns reward 0) or ``AutoresetMode.SAME_STEP``
    (the ending step returns the new episode's first observation; the last one is in
    ``infos["final_obs"]`` where ``infos["_final_obs"]`` is true). Environment ``i`` of a
    reset with ``seed`` is seeded ``seed + i``.
    """

    def __init__(self, num_envs, autoreset_mode=AutoresetMode.NEXT_STEP, copy=True,
                 observation=None, episode="training", episode_steps=6000,
                 targets_per_episode=100, benchmark_seed=101, divergence_radius_m=10.0,
                 rewards=None, trainer_config=None, render_mode=None, look_ahead=8,
                 disturbances=None):
        if render_mode is not None:
            raise ValueError("WaypointVectorEnv does not render; use WaypointEnv")
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs {num_envs!r}: expected an integer >= 1")
        autoreset_mode = AutoresetMode(autoreset_mode)
        if autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode {autoreset_mode}: NEXT_STEP or SAME_STEP")
        config, n = _config_json(observation, episode, episode_steps, targets_per_episode,
                                 benchmark_seed, divergence_radius_m, rewards, look_ahead)
        self._core = _core.VecEnv(int(num_envs), config,
                                  autoreset_mode == AutoresetMode.SAME_STEP,
                                  trainer_toml(trainer_config),
                                  disturbances_arg(disturbances))
        self.num_envs = int(num_envs)
        self.metadata = {"autoreset_mode": autoreset_mode}
        self.render_mode = None
        self.copy = copy
        self.observation_names = tuple(self._core.observation_names)
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)
        self.single_action_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._obs = np.zeros((self.num_envs, n), dtype=np.float32)
        self._final_obs = np.zeros((self.num_envs, n), dtype=np.float32)
        self._rewards = np.zeros(self.num_envs, dtype=np.float64)
        self._terminated = np.zeros(self.num_envs, dtype=np.bool_)
        self._truncated = np.zeros(self.num_envs, dtype=np.bool_)

    def _out(self, array):
        return array.copy() if self.copy else array

    def reset(self, *, seed=None, options=None):
        if seed is not None and not (isinstance(seed, (int, np.integer)) and seed >= 0):
            raise ValueError(f"seed {seed!r}: expected a non-negative integer (env i gets seed + i)")
        self._core.reset(self._obs, None if seed is None else int(seed))
        seeds = self._core.disturbance_seeds()
        infos = {} if seeds is None else {"disturbance_seed": np.array(seeds, dtype=np.uint64)}
        return self._out(self._obs), infos

    def step(self, actions):
        a = _as_actions(actions, (self.num_envs, 2))
        self._core.step(a, self._obs, self._rewards, self._terminated, self._truncated,
                        self._final_obs)
        infos = {}
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            done = self._terminated | self._truncated
            if done.any():
                infos = {"final_obs": self._final_obs.copy(), "_final_obs": done}
        return (self._out(self._obs), self._out(self._rewards), self._out(self._terminated),
                self._out(self._truncated), infos)

    def states(self):
        """Model states, shape (num_envs, 6)."""
        return self._core.states().reshape(self.num_envs, 6)

    def hits(self):
        """Targets hit in each environment's current episode."""
        return np.array(self._core.hits())
