"""Trains PPO (Stable-Baselines3) on ``fulcrum/HapticWall-v1`` and compares it with the zero, the
random and the scripted subject's policy under the same reward.

Needs the optional extra: ``pip install "./crates/fulcrum-py[rl]"`` (Stable-Baselines3 and
torch; never a dependency of the package; install torch's CPU build first, ``pip install torch
--index-url https://download.pytorch.org/whl/cpu``, or PyPI's CUDA build makes it 5.8 GB).
``--baselines-only`` evaluates the baselines without torch. On few cores, one torch thread is much
faster than torch's default (``--torch-threads``, default 1). Usage::

    python crates/fulcrum-py/examples/train_ppo.py --steps 300000 --out out/ppo

writes ``out/ppo/learning_curve.png`` (episode return and success rate against env steps),
``out/ppo/progress.csv``, ``out/ppo/summary.json`` (wall time, fps, the evaluation table),
``out/ppo/model.zip`` and ``out/ppo/vecnormalize.pkl`` (the observation scaling it was trained
with: ``VecNormalize.load``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def evaluate(make_env, policy, episodes: int, seed0: int) -> dict[str, float]:
    """Mean return, success rate and distance slid in contact over `episodes` held-out seeds."""
    returns, successes, slid = [], [], []
    for k in range(episodes):
        env = make_env()
        obs, info = env.reset(seed=seed0 + k)
        total, done = 0.0, False
        while not done:
            obs, r, te, tr, info = env.step(policy(obs))
            total += r
            done = te or tr
        returns.append(total)
        successes.append(bool(info.get("is_success", False)))
        slid.append(info.get("slid", 0.0))
        env.close()
    return {
        "return": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "success_rate": float(np.mean(successes)),
        "slid_mm": 1e3 * float(np.mean(slid)),
    }


def baselines(HapticWall, args) -> dict[str, dict[str, float]]:
    """The policies PPO is compared with, on the same held-out seeds."""
    rng = np.random.default_rng(args.seed)
    return {
        "zero": evaluate(HapticWall, lambda o: np.zeros(3, np.float32), args.eval_episodes, 10_000),
        "random": evaluate(HapticWall, lambda o: rng.uniform(-1, 1, 3).astype(np.float32), args.eval_episodes, 10_000),
        "scripted subject": evaluate(lambda: HapticWall(scripted=True), lambda o: np.zeros(3, np.float32), args.eval_episodes, 10_000),
        # The tip aimed along the wall at a constant 7 cm/s: the best constant action found.
        "constant slide": evaluate(HapticWall, lambda o: np.array([0.0, -0.7, 0.0], np.float32), args.eval_episodes, 10_000),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=300_000, help="env steps of training")
    ap.add_argument("--envs", type=int, default=4, help="environments (DummyVecEnv)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument("--torch-threads", type=int, default=1)
    ap.add_argument("--gamma", type=float, default=0.995, help="discount per env step (0.995: a 4 s horizon at 50 Hz)")
    ap.add_argument("--log-std-init", type=float, default=-1.0, help="initial log std of the Gaussian policy (-1: 0.37)")
    ap.add_argument(
        "--success-bonus", type=float, default=50.0,
        help="the success bonus PPO trains with (the env's default is 20; the evaluation uses the "
        "env's default reward): with 20, PPO settled on sliding 34 cm and stopping short of full "
        "insertion, where an unsafe vibration costs 10",
    )
    ap.add_argument("--out", type=Path, default=Path("out/ppo"))
    ap.add_argument(
        "--baselines-only", action="store_true",
        help="evaluate only the zero, random, scripted and constant policies (numpy only, no "
        "torch: the baseline rows of docs/python.md) and print them",
    )
    args = ap.parse_args()

    if args.baselines_only:
        from fulcrum.envs import HapticWall

        table = baselines(HapticWall, args)
        for name, row in table.items():
            print(f"{name:<18} return {row['return']:6.1f} ± {row['return_std']:4.1f}, "
                  f"success {round(row['success_rate'] * args.eval_episodes)}/{args.eval_episodes}, "
                  f"slid {row['slid_mm']:.0f} mm")
        return

    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import fulcrum  # noqa: F401  (registers the environments)
    from fulcrum.envs import HapticWall

    torch.set_num_threads(args.torch_threads)
    args.out.mkdir(parents=True, exist_ok=True)

    class Curve(BaseCallback):
        """Episode returns and successes as Monitor reports them (info["episode"], is_success)."""

        def __init__(self) -> None:
            super().__init__()
            self.rows: list[tuple[int, float, bool, float]] = []

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.rows.append(
                        (self.num_timesteps, info["episode"]["r"], bool(info.get("is_success", False)), info.get("slid", 0.0))
                    )
                    if len(self.rows) % 50 == 0:
                        recent = self.rows[-50:]
                        print(
                            f"{self.num_timesteps:>8} steps: return {np.mean([r[1] for r in recent]):7.2f}, "
                            f"success {np.mean([r[2] for r in recent]):.2f} (last 50 episodes)",
                            flush=True,
                        )
            return True

    venv = make_vec_env(
        "fulcrum/HapticWall-v1", n_envs=args.envs, seed=args.seed,
        env_kwargs={"rewards": {"success": args.success_bonus}},
    )
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=args.gamma)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=1024,
        batch_size=256,
        learning_rate=3e-4,
        gamma=args.gamma,
        gae_lambda=0.95,
        ent_coef=0.0,
        seed=args.seed,
        verbose=0,
        policy_kwargs={"net_arch": [64, 64], "log_std_init": args.log_std_init},
    )
    curve = Curve()
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=curve)
    wall = time.perf_counter() - t0
    model.save(args.out / "model.zip")
    venv.save(str(args.out / "vecnormalize.pkl"))  # the observation scaling the policy needs
    venv.training = False

    def ppo_policy(obs):
        action, _ = model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)
        return action[0]

    table = {"ppo": evaluate(HapticWall, ppo_policy, args.eval_episodes, 10_000)}
    table.update(baselines(HapticWall, args))
    summary = {
        "command": "python crates/fulcrum-py/examples/train_ppo.py " + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
        ),
        "env_steps": args.steps,
        "wall_time_s": wall,
        "fps": args.steps / wall,
        "episodes": len(curve.rows),
        "evaluation": table,
        "torch_threads": args.torch_threads,
        "success_bonus": args.success_bonus,
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    with open(args.out / "progress.csv", "w") as f:
        f.write("env_steps,return,success,slid_m\n")
        for s, r, ok, d in curve.rows:
            f.write(f"{s},{r},{int(ok)},{d}\n")
    plot(curve.rows, table, args.out / "learning_curve.png", summary)
    print(json.dumps(summary, indent=2))


def plot(rows, table, path: Path, summary) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no learning_curve.png")
        return
    steps = np.array([r[0] for r in rows])
    ret = np.array([r[1] for r in rows])
    ok = np.array([r[2] for r in rows], dtype=float)
    k = max(1, len(rows) // 30)
    smooth = lambda x: np.convolve(x, np.ones(k) / k, mode="valid")  # noqa: E731
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    a.plot(steps, ret, ".", alpha=0.2, color="tab:blue")
    if len(rows) >= k:
        a.plot(steps[k - 1 :], smooth(ret), color="tab:blue", label=f"PPO (training episodes, success bonus {summary['success_bonus']:g})")
    for name, color in [("zero", "gray"), ("random", "tab:orange"), ("scripted subject", "tab:green"),
                        ("constant slide", "tab:purple")]:
        a.axhline(table[name]["return"], color=color, ls="--", label=f"{name} (evaluation)")
    a.set_xlabel("env steps (50 Hz)")
    a.set_ylabel("episode return")
    a.legend(fontsize=7)
    if len(rows) >= k:
        b.plot(steps[k - 1 :], smooth(ok), color="tab:blue")
    b.set_ylim(-0.05, 1.05)
    b.set_xlabel("env steps (50 Hz)")
    b.set_ylabel("success rate (training episodes)")
    fig.suptitle(
        f"PPO on fulcrum/HapticWall-v1: {summary['env_steps']} steps in {summary['wall_time_s']:.0f} s "
        f"({summary['fps']:.0f} fps)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
