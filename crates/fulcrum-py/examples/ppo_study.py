"""A study of long trials for PPO on a haptic task: each trial trains for the benchmark's whole
budget (300 000 env steps) and is scored by its success rate on validation worlds.

The Zoo's own study (docs/python.md, "Tuned hyperparameters") scored trials of 50 000 steps by
their return, and what learned fastest in 50 000 steps was not what ended best. Here each trial is
what a row of the table is: the benchmark's learner (``benchmark.build_model``, from the Zoo
entry of ``hyperparams/ppo.yml`` with the trial's values put in), trained for the full budget on
seed 0, evaluated with its mean action on ``--episodes`` validation worlds (seeded from
``VALIDATION``: neither the training worlds nor the benchmark's held-out ones, which stay for the
table). Optuna's TPE sampler proposes the values around the shipped entry once ``--startup``
trials have finished (the two entry trials among them: random before); the median pruner stops
a trial whose validation success at half its budget is below the median of the completed trials
at that point. Several processes can share the study (``<out>/study.db``, SQLite): one per
core. A trial whose process was stopped is marked failed once it has been silent for 3 minutes
(Optuna's heartbeat), and a stopped entry trial is run again. Needs the ``rl`` extra. Usage::

    # in two shells (one per core), the same storage, --worker 0 and 1:
    python crates/fulcrum-py/examples/ppo_study.py --out out/ppo-study --trials 8 --worker 0

and, after it, ``python crates/fulcrum-py/examples/ppo_study.py --out out/ppo-study --held-out``
evaluates every completed trial on the benchmark's held-out worlds (for the record: the study
chooses nothing by them). It writes ``<out>/trial-<n>/`` (each trial's ``<i>.monitor.csv``, ``progress.csv``, ``model.zip``),
``<out>/study.db`` and, after each trial, ``<out>/trials.csv`` (every trial: the completed ones
best first, then the pruned ones by their value at half the budget, then the failed ones).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import benchmark  # noqa: E402  (the benchmark's learner, beside this file)

#: The shipped entry's values, in the sampler's terms: the study's first trials (worker 0 without
#: the depth shaping, worker 1 with it), so that every trial is compared with the entry on the
#: same validation worlds.
ENTRY = {"net_arch": "64x64", "log_std_init": -1.0, "n_steps": 512, "batch_size": 64, "n_epochs": 10,
         "one_minus_gamma": 0.005, "gae_lambda": 0.98, "learning_rate": 3e-4, "clip_range": 0.2,
         "sde_sample_freq": 64}

#: The first validation world's seed (a vector env's worlds are drawn from it and their index; the
#: benchmark's held-out worlds from 1 000 000, training's from SB3's seeds 0-3, then random ones).
VALIDATION = 2_000_000


def sample(trial) -> dict:
    """The trial's values, around the shipped entry (its values among the choices)."""
    net = trial.suggest_categorical("net_arch", ["64x64", "256x256"])
    log_std = trial.suggest_float("log_std_init", -2.0, 0.0)
    cfg = {
        "n_steps": trial.suggest_categorical("n_steps", [256, 512, 1024]),
        "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256]),
        "n_epochs": trial.suggest_categorical("n_epochs", [5, 10, 20]),
        "gamma": 1.0 - trial.suggest_float("one_minus_gamma", 1e-3, 1e-2, log=True),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.95, 0.98, 0.99]),
        "learning_rate": f"lin_{trial.suggest_float('learning_rate', 1e-4, 1e-3, log=True):.3g}",
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "sde_sample_freq": trial.suggest_categorical("sde_sample_freq", [16, 64, 256]),
        "policy_kwargs": f"dict(log_std_init={log_std:.3f}, net_arch=[{net.replace('x', ', ')}])",
    }
    per_m = trial.suggest_categorical("depth_shaping_per_m", [0.0, 100.0])
    if per_m > 0:
        cfg["env_wrapper"] = [{"fulcrum.wrappers.DepthShaping": {"per_m": per_m}}]
    return cfg


def validation_success(task: str, model, episodes: int) -> float:
    """The model's success rate with its mean action on the validation worlds."""
    from fulcrum import baselines

    def act(obs, k):
        return model.predict(obs, deterministic=True)[0]

    return float(baselines.evaluate(task, act, episodes, seed=VALIDATION, parallel=False).summary()["success"])


def objective(trial, task: str, out: Path, episodes: int, steps: int) -> float:
    import optuna
    from stable_baselines3.common.callbacks import BaseCallback

    cfg = dict(benchmark.zoo_config("ppo", task))
    cfg.update(sample(trial))
    cfg.pop("n_timesteps", None)
    model, venv, _norm, _budget = benchmark.build_model("ppo", cfg, task, 0, out / f"trial-{trial.number}")

    class Halfway(BaseCallback):
        """At half the budget: report the validation success, and stop a trial below the median."""

        def __init__(self):
            super().__init__()
            self.pruned = False
            self.reported = False

        def _on_step(self) -> bool:
            if self.reported or self.num_timesteps < steps // 2:
                return True
            self.reported = True
            s = validation_success(task, self.model, episodes)
            trial.set_user_attr("halfway", s)
            trial.report(s, self.num_timesteps)
            self.pruned = trial.should_prune()
            return not self.pruned

    cb = Halfway()
    try:
        model.learn(total_timesteps=steps, callback=cb)
        if cb.pruned:
            raise optuna.TrialPruned()
        model.save(out / f"trial-{trial.number}" / "model.zip")
        return validation_success(task, model, episodes)
    finally:
        venv.close()


def write_trials(study, path: Path) -> None:
    """Every trial of the study: the completed ones best first, then the pruned ones (their value
    is the one at half the budget), then the rest; written whole or not at all (another worker
    may be writing it too)."""
    df = study.trials_dataframe(attrs=("number", "value", "state", "params", "user_attrs", "duration"))
    rank = df["state"].map({"COMPLETE": 0, "PRUNED": 1}).fillna(2)
    df = df.assign(_rank=rank).sort_values(["_rank", "value"], ascending=[True, False], na_position="last")
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    df.drop(columns="_rank").to_csv(tmp, index=False)
    os.replace(tmp, path)


def held_out(out: Path, task: str) -> dict:
    """Every completed trial's model on the benchmark's held-out worlds, as a row of the table is
    evaluated (``benchmark.evaluate_model``: the mean action and sampled actions): for the record,
    after the study; nothing is chosen by it. Written to ``<out>/held-out.json``."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    rows = {}
    for model_zip in sorted(out.glob("trial-*/model.zip"), key=lambda p: int(p.parent.name.split("-")[1])):
        r = benchmark.evaluate_model(task, PPO.load(model_zip, device="cpu"), None)
        rows[model_zip.parent.name] = {"success": r["success"], "sampled_success": r["sampled"]["success"]}
        print(f"{model_zip.parent.name}: held-out success {r['success']:.2f} (sampled {r['sampled']['success']:.2f})")
    benchmark.write_json(out / "held-out.json", rows)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--task", default="fulcrum/HapticWall-v2",
                    choices=["fulcrum/HapticWall-v2", "fulcrum/HapticWallHand-v2"])
    ap.add_argument("--trials", type=int, default=8, help="trials this process runs (1-100)")
    ap.add_argument("--worker", type=int, default=0, help="this process's number: seeds its sampler (0-63)")
    ap.add_argument("--episodes", type=int, default=30, help="validation worlds per evaluation (10-200)")
    ap.add_argument("--steps", type=int, default=300_000, help="env steps per trial (10 000-3 000 000)")
    ap.add_argument("--held-out", action="store_true",
                    help="run no trial: evaluate every completed trial's model on the benchmark's held-out worlds")
    ap.add_argument("--startup", type=int, default=6,
                    help="finished trials (the entry's among them) before TPE proposes (1-50)")
    a = ap.parse_args()
    for name, v, lo, hi in (("--trials", a.trials, 1, 100), ("--worker", a.worker, 0, 63),
                            ("--episodes", a.episodes, 10, 200), ("--steps", a.steps, 10_000, 3_000_000),
                            ("--startup", a.startup, 1, 50)):
        if not lo <= v <= hi:
            ap.error(f"{name} must be in [{lo}, {hi}], got {v}")
    if a.held_out:
        if not any(a.out.glob("trial-*/model.zip")):
            ap.error(f"--held-out: no trial-*/model.zip in {a.out}")
        held_out(a.out, a.task)
        return
    if benchmark.zoo_config("ppo", a.task).get("normalize"):
        # Refused here, not in a trial: an exit inside Optuna's loop would leave the trial running.
        ap.error(f"--task {a.task}: its entry in hyperparams/ppo.yml normalizes the observation, "
                 "and the study evaluates the raw one")
    import optuna

    a.out.mkdir(parents=True, exist_ok=True)
    # A running trial beats every minute; one whose process was stopped (killed, the machine
    # restarted) is marked failed after 3 silent minutes, when a worker next starts or asks.
    storage = optuna.storages.RDBStorage(f"sqlite:///{a.out / 'study.db'}", heartbeat_interval=60, grace_period=180)
    study = optuna.create_study(
        study_name=f"ppo-{a.task.split('/')[-1]}", storage=storage,
        load_if_exists=True, direction="maximize",
        sampler=optuna.samplers.TPESampler(n_startup_trials=a.startup, seed=a.worker),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=a.startup // 2, n_warmup_steps=0))
    optuna.storages.fail_stale_trials(study)
    # The entry's trial of this worker, unless one ran or waits (a stopped one is run again).
    if a.worker < 2 and not any(t.user_attrs.get("entry") == a.worker and t.state != optuna.trial.TrialState.FAIL
                                for t in study.trials):
        study.enqueue_trial(dict(ENTRY, depth_shaping_per_m=100.0 * a.worker), user_attrs={"entry": a.worker})
    for _ in range(a.trials):
        study.optimize(lambda t: objective(t, a.task, a.out, a.episodes, a.steps), n_trials=1)
        write_trials(study, a.out / "trials.csv")
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:  # every trial pruned, failed or still running elsewhere (Optuna's best_trial would raise)
        sys.exit(f"no completed trial in {a.out / 'study.db'} yet: see {a.out / 'trials.csv'}")
    best = max(done, key=lambda t: t.value)
    print(f"best trial {best.number}: validation success {best.value:.2f}; {best.params}")
    if not math.isfinite(best.value):
        sys.exit(1)


if __name__ == "__main__":
    main()
