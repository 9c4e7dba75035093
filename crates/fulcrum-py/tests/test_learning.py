"""Learnability, shown rather than claimed: the cross-entropy method (numpy only) on a linear
policy learns the HapticWall slide on a shortened episode, and beats the zero and the random
policy by a stated margin. The full task with PPO is `examples/train_ppo.py` (README)."""

from __future__ import annotations

import numpy as np
import pytest

from fulcrum.envs import HapticWall

# A shortened task: 3 s of the slide at 50 Hz (150 env steps). At the hand's top speed the tip
# could cover ~30 cm; the scripted subject's 2 cm/s covers 6 cm.
STEPS = 150


def features(obs: np.ndarray, env: HapticWall) -> np.ndarray:
    """The task part of the observation, scaled to order 1, and a bias."""
    start = env._mask[1]
    felt, vel, pen, offset = obs[start : start + 3], obs[start + 3 : start + 6], obs[start + 6], obs[start + 7 : start + 10]
    return np.concatenate([felt / 5.0, vel / 0.05, [pen / 0.002], offset / 0.02, [1.0]])


def episode(env: HapticWall, policy, seed: int) -> float:
    obs, _ = env.reset(seed=seed)
    total = 0.0
    for _ in range(STEPS):
        obs, r, te, tr, _ = env.step(policy(obs))
        total += r
        if te or tr:
            break
    return total


def linear(theta: np.ndarray, env: HapticWall):
    w = theta.reshape(3, -1)
    return lambda obs: np.tanh(w @ features(obs, env))


def test_cross_entropy_on_a_linear_policy_beats_zero_and_random():
    env = HapticWall(max_episode_steps=STEPS)
    dim = 3 * features(env.reset(seed=0)[0], env).size
    rng = np.random.default_rng(0)
    zero = np.mean([episode(env, lambda o: np.zeros(3), s) for s in (100, 101)])
    random = np.mean(
        [episode(env, lambda o: rng.uniform(-1, 1, 3), s) for s in (100, 101, 102, 103)]
    )
    mean, std = np.zeros(dim), np.full(dim, 0.5)
    # 16 candidates and 4 elites over 6 iterations learned the slide for 2 of 6 search seeds
    # (the search, not the task, was the weak part); 32 and 6 over 8 for each of 6 seeds (held-out
    # score 8.0 to 54.9), in about 25 s.
    population, elite = 32, 6
    for it in range(8):
        thetas = mean + std * rng.standard_normal((population, dim))
        # Common random numbers: every candidate of an iteration on the same seed.
        scores = np.array([episode(env, linear(t, env), 10 + it) for t in thetas])
        best = thetas[np.argsort(scores)[-elite:]]
        mean, std = best.mean(axis=0), best.std(axis=0) + 0.05
    learned = np.mean([episode(env, linear(mean, env), s) for s in (100, 101)])
    # Held-out seeds. 1 point is 1 cm slid in soft contact: the zero policy holds the start
    # (0), a random one wanders off and fails (about -7); the learned one must slide 5 cm more
    # than either in 3 s, near the scripted subject's 6 cm (2 cm/s). The six search seeds tried
    # gave 8.0 to 54.9: the margin leaves room for another seed's search, not for a policy that
    # stands.
    margin = 5.0
    print(f"CEM: learned {learned:.2f}, zero {zero:.2f}, random {random:.2f}")
    assert learned > max(zero, random) + margin, (learned, zero, random)


def test_the_benchmark_makes_its_table_of_baselines(tmp_path):
    """`examples/benchmark.py --rows baselines` (numpy only): every baseline row of a task, on
    held-out seeds, in results.md and results.csv; run again, it keeps what it has, unless its
    rows were of another version of the task (another fingerprint): then it evaluates again."""
    import csv
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "examples" / "benchmark.py"
    cmd = [sys.executable, str(script), "--out", str(tmp_path), "--tasks", "fulcrum/FulcrumCircle-v2",
           "--rows", "baselines", "--episodes", "6"]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=600)
    table = (tmp_path / "results.md").read_text()
    for row in ("zero", "random", "constant (", "circle (the paper's)", "circle, 1 s a turn"):
        assert f"| fulcrum/FulcrumCircle-v2 | {row}" in table, table
    rows = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert len(rows) == 5 and all(int(r["episodes"]) == 6 for r in rows)
    random = next(r for r in rows if r["row"] == "random")
    assert float(random["success"]) <= 0.2  # the random motion reaches the tissue
    kept = (tmp_path / "fulcrum_FulcrumCircle-v2" / "baselines.json").stat().st_mtime_ns
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=600)
    path = tmp_path / "fulcrum_FulcrumCircle-v2" / "baselines.json"
    assert path.stat().st_mtime_ns == kept
    import json

    old = json.loads(path.read_text())
    assert len({r["task_fingerprint"] for r in old}) == 1
    path.write_text(json.dumps([dict(r, task_fingerprint="0", success=0.99) for r in old]))
    run = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=600)
    assert "of another version" in run.stdout, run.stdout
    timeless = lambda rows: [{k: v for k, v in r.items() if k != "eval_s"} for r in rows]  # noqa: E731
    assert timeless(json.loads(path.read_text())) == timeless(old)  # evaluated again: the same numbers


def test_the_zoo_files_have_an_entry_per_task_within_the_benchmarks_budgets():
    """hyperparams/ppo.yml and sac.yml (the RL Zoo's format, read with its loader) hold an entry
    for every -v2 task, with the issue's budgets (PPO 300k on HapticWall, SAC 100k) and what the
    benchmark's learner needs (a policy, n_envs)."""
    yaml = pytest.importorskip("yaml")
    from pathlib import Path

    from fulcrum.envs import TASKS

    here = Path(__file__).resolve().parents[1] / "hyperparams"
    v2 = [t[0] for t in TASKS if t[0].endswith("-v2")]
    for algo, budget in (("ppo", 3e5), ("sac", 1e5)):
        table = yaml.safe_load((here / f"{algo}.yml").read_text())  # as rl_zoo3 reads it
        assert set(v2) <= set(table), (algo, sorted(table))
        for task in v2:
            entry = table[task]
            assert entry["policy"] == "MlpPolicy" and int(entry["n_envs"]) >= 1, (algo, task)
            assert isinstance(entry.get("policy_kwargs", ""), str)  # the Zoo evaluates it
            assert float(entry["n_timesteps"]) == budget, (algo, task)


def test_the_benchmark_reports_a_learner_with_its_mean_and_its_sampled_actions(tmp_path, capsys):
    """A learner's evaluation holds both (``eval.json``'s ``sampled``): the table has a row for
    each, the mean ± std over the seeds of each, and results.csv the sampled figures as
    ``sampled_*`` columns; a learner evaluated before (no ``sampled``) has the first row only; a
    run of the task's observation as it was before a change (another shape, or none recorded)
    is left out of the table and is not finished, so the benchmark trains it again; so is a run
    of the same shape but another version of the task (another fingerprint), and a run of the
    task as it is but trained with other hyperparameters than its row's entry now has (a Zoo
    file edited since), or with none recorded."""
    import csv
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "benchmark.py"
    spec = importlib.util.spec_from_file_location("benchmark_under_test", path)
    bm = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bm)
    task = "fulcrum/FulcrumCircle-v2"
    import gymnasium as gym

    shape = list(gym.make(task).observation_space.shape)
    for seed, (mean, sampled) in enumerate([(0.1, 0.5), (0.3, 0.7)]):
        d = bm.run_dir(tmp_path, task, "ppo-default", seed)
        d.mkdir(parents=True)
        summary = lambda s: {"episodes": 50, "return": 10 * s, "return_std": 1.0, "success": s,  # noqa: E731
                             "error": 0.01, "error_std": 0.001}
        row = dict(summary(mean), sampled=summary(sampled), train_s=1.0, env_steps=300_000,
                   steps_asked=300_000, fps=500.0, observation_shape=shape,
                   task_fingerprint=bm.task_fingerprint(task), hyperparameters=bm.entry("ppo-default", task))
        (d / "eval.json").write_text(json.dumps(row))
        assert bm.finished(d, task, "ppo-default", None) and bm.finished(d, task, "ppo-default", 300_000)
        assert not bm.finished(d, task, "ppo-default", 100_000)
        assert bm.stale(row, task, "ppo-default") is None
    # The same run read as the tuned row: its entry is not ppo.yml's.
    why = bm.stale(row, task, "ppo-tuned")
    assert why is not None and "ppo.yml" in why and "n_steps unset -> 512" in why, why
    # A key set to null counts, and says so; a run trained for --steps is not held to the file's
    # budget (n_timesteps), a run trained to it is.
    why = bm.stale(dict(row, hyperparameters=dict(row["hyperparameters"], env_wrapper=None)), task, "ppo-default")
    assert why is not None and "env_wrapper None -> unset" in why, why
    tuned = bm.entry("ppo-tuned", task)
    for steps_asked, budget, is_stale in [(2048, 1e6, False), (1_000_000, 1e6, True), (300_000, 3e5, False)]:
        e = dict(row, steps_asked=steps_asked, hyperparameters=dict(tuned, n_timesteps=budget))
        assert (bm.stale(e, task, "ppo-tuned") is not None) == is_stale, (steps_asked, budget, bm.stale(e, task, "ppo-tuned"))
    # Runs of another version of the task: a value short, nothing recorded, the same shape but
    # another fingerprint (a change of the reward, as FulcrumCircle-v2's forfeit was); runs of
    # the task as it is, trained with another entry (n_envs 8) or with none recorded.
    now = {"observation_shape": shape, "task_fingerprint": bm.task_fingerprint(task)}
    for seed, stale, why in [(2, {"observation_shape": [shape[0] - 1], "task_fingerprint": "0"},
                              f"observation of {[shape[0] - 1]} values"),
                             (3, {}, "before the benchmark recorded the task's fingerprint"),
                             (4, {"observation_shape": shape, "task_fingerprint": "0"}, "another version"),
                             (5, dict(now, hyperparameters=dict(bm.DEFAULT_ENTRY, n_envs=8)),
                              "other hyperparameters than ppo-default's (Stable-Baselines3's defaults on 4 "
                              "envs; n_envs 8 -> 4)"),
                             (6, now, "before the benchmark recorded its hyperparameters")]:
        d = bm.run_dir(tmp_path, task, "ppo-default", seed)
        d.mkdir(parents=True)
        e = dict(summary(0.9), env_steps=300_000, fps=1.0, **stale)
        (d / "eval.json").write_text(json.dumps(e))
        (d / "model.zip").write_bytes(b"")  # never loaded: a stale run is skipped first
        assert not bm.finished(d, task, "ppo-default", None)
        assert why in bm.stale(e, task, "ppo-default"), bm.stale(e, task, "ppo-default")
    # --reevaluate skips them (no model is loaded: an empty model.zip would fail to), and leaves
    # their eval.json as it was; evaluated again, a run keeps its training's figures.
    before = {s: (bm.run_dir(tmp_path, task, "ppo-default", s) / "eval.json").read_text() for s in (2, 3, 4, 5, 6)}
    bm.reevaluate(tmp_path, [task], ["ppo-default"])
    out = capsys.readouterr().out
    assert out.count("skipped") == 5 and "another version" in out and "other hyperparameters" in out, out
    assert all((bm.run_dir(tmp_path, task, "ppo-default", s) / "eval.json").read_text() == t
               for s, t in before.items())
    kept = bm.training_figures(dict(row, success=0.0))
    assert kept["task_fingerprint"] == bm.task_fingerprint(task) and "success" not in kept
    assert kept["hyperparameters"] == bm.entry("ppo-default", task)
    assert set(kept) == set(bm.TRAINING_KEYS)
    old = bm.run_dir(tmp_path, task, "ppo-tuned", 0)
    old.mkdir(parents=True)
    (old / "eval.json").write_text(json.dumps({"episodes": 50, "return": 1.0, "return_std": 0.0, "success": 0.9,
                                               "error": 0.002, "error_std": 0.0, "env_steps": 300_000, "fps": 1.0,
                                               "observation_shape": shape,
                                               "task_fingerprint": bm.task_fingerprint(task),
                                               "hyperparameters": bm.entry("ppo-tuned", task)}))
    bm.report([task], ["ppo-default", "ppo-tuned"], tmp_path, {})
    table = (tmp_path / "results.md").read_text()
    assert "| ppo-default (300k steps, 500 steps/s) | 2 | 2.0 ± 1.4 | 20 ± 14 % (per seed: 10, 30) |" in table, table
    assert "| ppo-default, sampled actions | 2 | 6.0 ± 1.4 | 60 ± 14 % (per seed: 50, 70) |" in table, table
    assert "ppo-tuned (300k" in table and "ppo-tuned, sampled" not in table, table
    rows = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert [float(r["sampled_success"]) for r in rows if r["row"] == "ppo-default"] == [0.5, 0.7]
    assert all("hyperparameters" not in r for r in rows)  # a dict per row: the same for every seed
    assert all("sampled" not in r for r in rows)


def test_the_benchmarks_learner_records_its_entry_and_a_retrained_run_starts_clean(tmp_path):
    """``learner`` records the hyperparameters it trained with, so its own run is current (the
    learner, its model and the evaluation stubbed: no SB3 needed); a run trained again first
    loses what its earlier training wrote (an old ``vecnormalize.pkl`` would be loaded with the
    new model, old monitor files read into its learning curve), and keeps nothing else away."""
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "benchmark.py"
    spec = importlib.util.spec_from_file_location("benchmark_learner_under_test", path)
    bm = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bm)
    task = "fulcrum/FulcrumCircle-v2"
    import gymnasium as gym

    space = gym.make(task).observation_space
    built = []

    class Model:
        num_timesteps = 0

        def learn(self, total_timesteps):
            self.num_timesteps = total_timesteps

        def save(self, p):
            Path(p).write_bytes(b"model")

    class Venv:
        observation_space = space

    def build_model(algo, cfg, task_, seed, out):
        built.append(cfg)
        return Model(), Venv(), False, 300_000

    bm.build_model = build_model
    bm.evaluate_model = lambda task_, model, norm: {"episodes": bm.EPISODES, "success": 0.5}
    d = tmp_path / "run"
    d.mkdir()
    bm.learner("ppo-tuned", task, 0, None, d)
    e = json.loads((d / "eval.json").read_text())
    assert built == [bm.entry("ppo-tuned", task)] and e["hyperparameters"] == built[0]
    assert bm.stale(e, task, "ppo-tuned") is None and bm.finished(d, task, "ppo-tuned", None)
    assert "other hyperparameters" in bm.stale(e, task, "ppo-default")
    for name in ("vecnormalize.pkl", "progress.csv", "0.monitor.csv", "7.monitor.csv", "train.log", "notes.txt"):
        (d / name).write_text("old")
    bm.clear_run(d)
    assert sorted(f.name for f in d.iterdir()) == ["notes.txt", "train.log"]


def test_a_tasks_fingerprint_is_its_behaviour_a_reward_change_of_the_same_shape_changes_it():
    """The benchmark's ``task_fingerprint``: the same twice (same seed, same numbers); a change
    of the reward at the ending only, and only from the rollout's 15th episode on (the
    observation's shape kept, as FulcrumCircle-v2's forfeit kept it), changes it, so that runs
    of the task before the change train again. And what the rollout meets, which docs/python.md
    states: on FulcrumCircle-v2, the time limit with and without success, and the tissue."""
    import importlib.util
    from pathlib import Path

    import gymnasium as gym

    path = Path(__file__).resolve().parents[1] / "examples" / "benchmark.py"
    spec = importlib.util.spec_from_file_location("benchmark_fingerprint_under_test", path)
    bm = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bm)

    class LateEndingsCostMore(gym.Wrapper):
        resets = 0

        def reset(self, **kwargs):
            LateEndingsCostMore.resets += 1
            return self.env.reset(**kwargs)

        def step(self, action):
            obs, r, term, trunc, info = self.env.step(action)
            if term and LateEndingsCostMore.resets >= 15:  # a failure of the 15th episode on
                r -= 1.0
            return obs, r, term, trunc, info

    task = "fulcrum_test/FingerprintedCircle-v0"
    made = lambda changed: (LateEndingsCostMore if changed else (lambda e: e))(  # noqa: E731
        gym.make("fulcrum/FulcrumCircle-v2").unwrapped)
    prints = []
    for changed in (False, False, True):
        gym.registry.pop(task, None)
        gym.register(task, entry_point=lambda changed=changed: made(changed), max_episode_steps=150)
        LateEndingsCostMore.resets = 0
        bm._FINGERPRINTS.clear()
        prints.append(bm.task_fingerprint(task))
    gym.registry.pop(task, None)
    assert prints[0] == prints[1]
    assert prints[2] != prints[0]
    # (The wrapper changed something only if a late episode ended on a failure.)
    _, endings = bm.fingerprint_rollout("fulcrum/FulcrumCircle-v2")
    assert len(endings) >= 20 and any(e != "time limit" for e, _ in endings[14:]), endings
    assert ("time limit", True) in endings and ("time limit", False) in endings and ("tissue", False) in endings


def test_slide_headings_reports_the_heading_slid_and_the_walls_downhill():
    """`examples/slide_headings.py`'s measure (numpy only, with a policy standing in for a
    model): a constant aim slides at one heading on every world (its mean resultant length near
    1), whatever the drawn walls' downhill headings (spread: far from 1), and the cosine is
    that of the angle between the two."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "slide_headings.py"
    spec = importlib.util.spec_from_file_location("slide_headings_under_test", path)
    sh = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sh)
    assert sh.resultant_length(np.array([0.3, 0.3])) == pytest.approx(1.0)
    assert sh.resultant_length(np.array([0.0, np.pi])) == pytest.approx(0.0, abs=1e-12)
    aim = np.array([-0.49, 0.49, -0.06], dtype=np.float32)  # towards 135°, into the wall
    r = sh.slides("fulcrum/HapticWall-v2", lambda obs: np.tile(aim, (len(obs), 1)), 8)
    moved = r["distance"] > 0.02
    assert moved.sum() >= 6, r["distance"]
    assert sh.resultant_length(r["slide"][moved]) > 0.95
    assert np.all(np.abs(np.angle(np.exp(1j * (r["slide"][moved] - np.radians(135))))) < np.radians(30))
    assert sh.resultant_length(r["downhill"]) < 0.8
    assert r["cos"] == pytest.approx(np.cos(r["slide"] - r["downhill"]))
    # Downhill is downhill: the tip, kept on the wall, sinks where the slide's cosine with the
    # downhill heading is positive and rises where it is negative.
    clear = moved & (np.abs(r["cos"]) > 0.3)
    assert clear.sum() >= 3, r["cos"]
    assert np.all(np.sign(r["rise"][clear]) == -np.sign(r["cos"][clear])), (r["rise"], r["cos"])
    assert set(r["ending"]) <= {"success", "out-of-contact", "withdrawn", "inside-body", "breakthrough",
                                "unsafe", "diverged", "time limit"}


def test_heading_ceiling_solves_a_world_at_some_headings_and_not_others():
    """`examples/heading_ceiling.py` (numpy only): on the first held-out worlds of HapticWall-v2
    a scripted slide succeeds at some headings and fails at others, each by its own ending
    (world 1 at 30° succeeds, at 180° ends out of contact; world 0 at 210°, uphill there, lies
    flat: inside-body), so which way to slide decides a world; and absurd arguments are refused."""
    import importlib.util
    import subprocess
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "heading_ceiling.py"
    spec = importlib.util.spec_from_file_location("heading_ceiling_under_test", path)
    hc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hc)
    import gymnasium as gym

    from fulcrum.baselines import HELD_OUT

    env = gym.make("fulcrum/HapticWall-v2")
    assert hc.slide(env, HELD_OUT + 1, np.radians(30), 0.5) == (True, "success")
    assert hc.slide(env, HELD_OUT + 1, np.radians(180), 0.5) == (False, "out-of-contact")
    assert hc.slide(env, HELD_OUT + 0, np.radians(210), 0.5) == (False, "inside-body")
    for bad in (["--speed", "nan"], ["--worlds", "0"], ["--headings", "100"], ["--task", "fulcrum/FulcrumCircle-v2"]):
        run = subprocess.run([sys.executable, str(path), *bad], capture_output=True, text=True, timeout=60)
        assert run.returncode == 2 and f"error: {bad[0]} " in run.stderr, (bad, run.stderr)


def _ppo_study():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "ppo_study.py"
    spec = importlib.util.spec_from_file_location("ppo_study_under_test", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod, path


def test_the_ppo_studys_first_trial_is_the_shipped_entry_and_absurd_arguments_are_refused(tmp_path):
    """`examples/ppo_study.py`: its ENTRY, put through its sampler, gives back hyperparams/ppo.yml's
    HapticWall-v2 entry value for value (so the study's first trial is the shipped recipe, on
    the same validation worlds as the others); a trial with the depth shaping names the wrapper
    as the Zoo reads it; and out-of-range arguments exit 2 naming the flag, before any training."""
    import subprocess
    import sys

    study, path = _ppo_study()
    for bad in (["--trials", "0"], ["--episodes", "5"], ["--steps", "100"], ["--worker", "-1"], ["--startup", "0"]):
        run = subprocess.run([sys.executable, str(path), "--out", str(tmp_path / "study"), *bad],
                             capture_output=True, text=True, timeout=60)
        assert run.returncode == 2 and f"{bad[0]} must be in" in run.stderr, (bad, run.stderr)
    assert not (tmp_path / "study").exists()  # refused before anything was made
    optuna = pytest.importorskip("optuna")
    pytest.importorskip("yaml")
    shipped = study.benchmark.zoo_config("ppo", "fulcrum/HapticWall-v2")
    got = study.sample(optuna.trial.FixedTrial(dict(study.ENTRY, depth_shaping_per_m=0.0)))
    assert "env_wrapper" not in got
    assert float(got.pop("learning_rate")[4:]) == float(shipped["learning_rate"][4:])
    kwargs = eval(got.pop("policy_kwargs"), {"dict": dict})  # as the Zoo reads it
    assert kwargs == {"log_std_init": -1.0, "net_arch": [64, 64]}  # the yml's, with PPO's default net
    assert eval(shipped["policy_kwargs"], {"dict": dict}) == {"log_std_init": -1}
    assert got.pop("gamma") == pytest.approx(shipped["gamma"], abs=1e-12)
    ppo_defaults = {"n_epochs": 10, "clip_range": 0.2}  # SB3's, where the yml leaves them
    assert got == {k: shipped.get(k, ppo_defaults.get(k)) for k in got}, (got, shipped)
    shaped = study.sample(optuna.trial.FixedTrial(dict(study.ENTRY, depth_shaping_per_m=100.0)))
    assert shaped["env_wrapper"] == [{"fulcrum.wrappers.DepthShaping": {"per_m": 100.0}}]


def test_the_benchmarks_learner_applies_a_zoo_entrys_training_wrapper_and_refuses_one_that_changes_the_spaces(tmp_path):
    """`benchmark.build_model` reads ``env_wrapper`` as the Zoo does (a list of ``{class:
    kwargs}``): DepthShaping is applied to every training env; a wrapper that changes the
    observation (Gymnasium's TimeAwareObservation) is refused, since the benchmark evaluates the
    task itself."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("rl_zoo3")
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    import benchmark

    from fulcrum.wrappers import DepthShaping

    cfg = {"n_envs": 2, "policy": "MlpPolicy", "n_steps": 64,
           "env_wrapper": [{"fulcrum.wrappers.DepthShaping": {"per_m": 50.0}}]}
    model, venv, normalized, _ = benchmark.build_model("ppo", cfg, "fulcrum/HapticWall-v2", 0, tmp_path / "a")
    shaped = venv.envs[0]
    while not isinstance(shaped, DepthShaping) and hasattr(shaped, "env"):
        shaped = shaped.env
    assert isinstance(shaped, DepthShaping) and shaped.per_m == 50.0 and not normalized
    venv.close()
    bad = dict(cfg, env_wrapper="gymnasium.wrappers.TimeAwareObservation")
    with pytest.raises(SystemExit, match="changes the observation or action space"):
        benchmark.build_model("ppo", bad, "fulcrum/HapticWall-v2", 0, tmp_path / "b")
