"""Stable-Baselines3 PPO on the Rust vector environment, exported to a neural policy file the
autopilot flies, and scored on the evaluation sets 101-103 as `trainer eval` scores them.

    scripts/train-ppo            # makes its own venv with torch + SB3, then runs this
    python python/examples/ppo.py --out policies/ppo --timesteps 20000000

Writes OUT.json (the policy file), OUT.curve.png (validation hits on sets 201-203 against
environment steps) and OUT.results.json (figures, wall time, settings). The policy shipped is
the checkpoint with the most validation hits (scored every --curve-every steps). The network is SB3's
default MlpPolicy actor (two tanh layers of 64) on the report's eight inputs; observations
are normalised by VecNormalize, whose statistics are folded into the exported first layer.
"""

import argparse
import json
import os
import tempfile
import time

import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

import learning_to_fly as ltf

EVALUATION_SEEDS = (101, 102, 103)
VALIDATION_SEEDS = (201, 202, 203)


class Sb3VecEnv(VecEnv):
    """SB3's VecEnv interface over WaypointVectorEnv (SAME_STEP autoreset, as SB3 expects)."""

    def __init__(self, num_envs, seed, **env_kwargs):
        self.env = ltf.WaypointVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs)
        super().__init__(num_envs, self.env.single_observation_space, self.env.single_action_space)
        self._seed = seed
        self._actions = None

    def reset(self):
        obs, _ = self.env.reset(seed=self._seed)
        self._seed = None
        return obs

    def step_async(self, actions):
        self._actions = np.clip(actions, 0.0, 1.0).astype(np.float32)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.env.step(self._actions)
        dones = terminated | truncated
        out = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            out[i] = {"terminal_observation": infos["final_obs"][i],
                      "TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
        return obs, rewards.astype(np.float32), dones, out

    def close(self):
        pass

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.env, attr_name)] * self.num_envs

    def set_attr(self, attr_name, value, indices=None):
        setattr(self.env, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise NotImplementedError(method_name)

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * self.num_envs

    def seed(self, seed=None):
        self._seed = seed
        return [seed] * self.num_envs


def export(model, normaliser, path, provenance):
    """The deterministic actor (policy_net + action_net), normalisation folded in."""
    policy = model.policy
    linears = [m for m in policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    linears.append(policy.action_net)
    layers = [(m.weight.detach().cpu().numpy(), m.bias.detach().cpu().numpy()) for m in linears]
    rms = normaliser.obs_rms
    return ltf.export_mlp(path, layers, hidden_activation="tanh", output_activation="clip",
                          obs_mean=rms.mean, obs_std=np.sqrt(rms.var + normaliser.epsilon),
                          provenance=provenance)


def score(path, seeds):
    return [ltf.evaluate(path, targets=seed) for seed in seeds]


class Curve(BaseCallback):
    """Validation hits of the exported policy every `every` environment steps."""

    def __init__(self, normaliser, every, folder):
        super().__init__()
        self.normaliser, self.every, self.folder = normaliser, every, folder
        self.points, self.next_at = [], every
        self.best = (-1.0, None, None)  # (mean validation hits, at steps, layers)

    def _on_step(self):
        if self.num_timesteps >= self.next_at:
            self.next_at += self.every
            path = export(self.model, self.normaliser, os.path.join(self.folder, "now.json"), None)
            hits = [r["hits"] for r in score(path, VALIDATION_SEEDS)]
            mean = float(np.mean(hits))
            self.points.append((self.num_timesteps, mean))
            if mean > self.best[0]:
                self.best = (mean, self.num_timesteps, ltf.load_mlp_layers(path))
            print(f"{self.num_timesteps:>10} steps: validation hits {hits}", flush=True)
        return True


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="path prefix: OUT.json, OUT.curve.png, OUT.results.json")
    parser.add_argument("--timesteps", type=int, default=20_000_000)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--episode-steps", type=int, default=1000)
    parser.add_argument("--progress-reward", type=float, default=20.0, help="per metre closed")
    parser.add_argument("--off-screen-penalty", type=float, default=0.0, help="per second off screen")
    parser.add_argument("--log-std-init", type=float, default=-1.5, help="initial exploration (std e^x)")
    parser.add_argument("--curve-every", type=int, default=1_000_000)
    args = parser.parse_args()

    torch.set_num_threads(os.cpu_count() or 1)
    rewards = {"progress_per_m": args.progress_reward, "out_of_bounds_per_s": args.off_screen_penalty}
    env = Sb3VecEnv(args.envs, seed=args.seed, episode_steps=args.episode_steps, rewards=rewards)
    normaliser = VecNormalize(env, norm_obs=True, norm_reward=True, clip_obs=1e6, gamma=0.995)
    model = PPO("MlpPolicy", normaliser, n_steps=256, batch_size=2048, n_epochs=5, gamma=0.995,
                gae_lambda=0.95, learning_rate=3e-4, ent_coef=0.0, seed=args.seed, device="cpu",
                policy_kwargs={"log_std_init": args.log_std_init}, verbose=0)
    # SB3 starts the Gaussian's mean at 0, which here is both propellers off: a free fall that
    # teaches nothing. Start at hover (0.5, 0.5) instead.
    with torch.no_grad():
        model.policy.action_net.bias.fill_(0.5)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        curve = Curve(normaliser, args.curve_every, folder)
        model.learn(total_timesteps=args.timesteps, callback=curve)
    wall_secs = time.perf_counter() - started
    settings = {"timesteps": args.timesteps, "envs": args.envs, "episode_steps": args.episode_steps,
                "rewards": rewards, "n_steps": 256, "batch_size": 2048, "n_epochs": 5, "gamma": 0.995,
                "gae_lambda": 0.95, "learning_rate": 3e-4, "net_arch": "SB3 default (64, 64) tanh",
                "log_std_init": args.log_std_init, "action_net_bias_init": 0.5}
    # The checkpoint with the most validation hits (sets 201-203; the evaluation sets choose
    # nothing), or the last network when no checkpoint was scored.
    provenance = {"algorithm": "ppo (stable-baselines3)", "seed": args.seed,
                  "hyperparameters": settings, "training_wall_secs": wall_secs,
                  "training_steps": args.timesteps}
    if curve.points:
        _, chosen_at, net = curve.best
        settings["chosen_checkpoint_steps"] = chosen_at
        path = ltf.export_mlp(args.out + ".json", net["layers"], hidden_activation="tanh",
                              output_activation="clip", provenance=provenance)
    else:
        path = export(model, normaliser, args.out + ".json", provenance)
    evaluation = score(path, EVALUATION_SEEDS)
    results = {
        "wall_secs": wall_secs,
        "settings": settings,
        "seed": args.seed,
        "curve": curve.points,
        "chosen_checkpoint_steps": settings.get("chosen_checkpoint_steps"),
        "evaluation": [{k: r[k] for k in ("targets", "hits", "out_of_bounds_secs", "diverged",
                                          "thrust_change_per_step", "saturated_share")} for r in evaluation],
    }
    with open(args.out + ".results.json", "w", encoding="utf-8") as f:
        json.dump(results, f, indent=2)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, hits = zip(*curve.points, strict=True) if curve.points else ((), ())
    plt.figure(figsize=(7, 4))
    plt.plot(steps, hits, marker="o")
    plt.xlabel("environment steps")
    plt.ylabel("mean hits, validation sets 201-203")
    plt.title(f"PPO (SB3) on WaypointVectorEnv, {args.envs} envs, seed {args.seed}")
    plt.grid(alpha=0.3)
    plt.tight_layout()
    plt.savefig(args.out + ".curve.png", dpi=100)
    print(json.dumps(results["evaluation"]), f"wall {wall_secs:.0f} s")


if __name__ == "__main__":
    main()
