"""The Gymnasium environments: the env checkers, same seed same bits, each known reward hack
played in the real env, Gymnasium's conventions (info, is_success, pickling, vector and async
envs, rendering), and the vector env (parallel in Rust, next-step autoreset) equal to the
single env."""

from __future__ import annotations

import os
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fulcrum
from fulcrum.envs import FulcrumCircle, FulcrumCircleVector, HapticWall, HapticWallVector

from conftest import SCENES

IDS = ["fulcrum/HapticWall-v1", "fulcrum/FulcrumCircle-v1"]
V2 = ["fulcrum/HapticWall-v2", "fulcrum/HapticWallHand-v2", "fulcrum/FulcrumCircle-v2"]


@pytest.mark.parametrize("env_id", IDS)
def test_a_fixed_task_is_kept_and_gymnasium_says_its_randomized_version_exists(env_id):
    """The -v1 tasks are the scenes as written, kept for comparison; Gymnasium's registry tells
    whoever makes one that -v2 (the benchmark's task) exists."""
    with pytest.warns(DeprecationWarning, match="upgrading to version `v2`"):
        env = gym.make(env_id)
    assert env.unwrapped.setting is None


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_env_checker_passes_without_warnings(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


@pytest.mark.parametrize("env_id", IDS)
def test_spaces_are_normalised_and_finite(env_id):
    env = gym.make(env_id)
    a, o = env.action_space, env.observation_space
    assert a.dtype == np.float32 and (a.low == -1).all() and (a.high == 1).all()
    assert o.dtype == np.float32 and np.isfinite(o.low).all() and np.isfinite(o.high).all()
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        assert o.contains(obs)
        obs, *_ = env.step(a.sample())


def rollout(env, seed, policy, steps=200):
    obs, info = env.reset(seed=seed)
    out, rewards, infos = [obs], [], [info]
    for k in range(steps):
        obs, r, te, tr, info = env.step(policy(k, obs))
        out.append(obs)
        rewards.append(r)
        infos.append(info)
        if te or tr:
            break
    return np.array(out), np.array(rewards), infos


def slide(k, obs):
    return np.array([0.0, 0.3, -0.05], dtype=np.float32)


def test_same_seed_same_bits_other_seed_other_noise():
    env = HapticWall()
    a, ra, _ = rollout(env, 5, slide)
    b, rb, _ = rollout(env, 5, slide)
    c, _, _ = rollout(env, 6, slide)
    assert a.tobytes() == b.tobytes() and ra.tobytes() == rb.tobytes()
    assert a.tobytes() != c.tobytes()


def test_info_holds_the_truth_the_reward_terms_and_the_ending():
    env = HapticWall(max_episode_steps=30)
    _, rewards, infos = rollout(env, 1, slide, steps=30)
    # Through gym.make, max_episode_steps reaches the env too (Gymnasium keeps it for its
    # TimeLimit): the episode ends there with is_success in its info.
    made = gym.make("fulcrum/HapticWall-v1", max_episode_steps=7)
    _, r7, i7 = rollout(made, 1, slide, steps=30)
    assert len(r7) == 7 and i7[-1]["is_success"] is False
    # Beyond the env's own default of 1000 too.
    long = gym.make("fulcrum/HapticWall-v1", max_episode_steps=1200)
    _, r, _ = rollout(long, 1, lambda k, o: np.zeros(3, dtype=np.float32), steps=1300)
    assert len(r) == 1200
    terms = ["reward_progress", "reward_penetration", "reward_vibration", "reward_force", "reward_ending"]
    for r, info in zip(rewards, infos[1:]):
        assert set(info) >= {"true_tip", "true_fulcrum", "true_wrist", "penetration", "insertion_depth",
                             "slid", "contact_share", "vibration", "hand_force", "ending", *terms}
        assert r == pytest.approx(sum(info[t] for t in terms), abs=1e-12)
    assert infos[-1]["is_success"] is False and infos[-1]["ending"] is None  # truncated
    # The start of the slide: the tip in soft contact, about 7.5 cm below the incision.
    first = infos[0]
    assert 0.0 <= first["penetration"] <= 0.003, first["penetration"]
    assert 0.07 < first["insertion_depth"] < 0.09


def play(env, policy, seed=3, steps=2000):
    env.reset(seed=seed)
    total, info = 0.0, {}
    for k in range(steps):
        _, r, te, tr, info = env.step(policy(k))
        total += r
        if te or tr:
            return total, info, te, tr
    return total, info, False, False


def test_withdrawing_the_instrument_is_a_failure():
    """The v0 hack: pull the handle out of the body (v0 scored it as full insertion, +296)."""
    env = HapticWall(action="force")
    total, info, te, _ = play(env, lambda k: np.array([0.0, -0.125, 0.3]))
    assert te and info["ending"] == "withdrawn" and info["is_success"] is False, info
    assert info["insertion_depth"] <= 0.0
    assert total < -9.0, total


def test_turning_the_instrument_over_through_the_incision_is_a_failure():
    """What SB3's PPO learned with its defaults: tilt the instrument until the wrist goes below
    the skin and the tip comes out above it, the shaft still through the trocar (the episode ran
    to its time limit). Aiming the tip up and sideways does it (``action="tip"``), and so does
    swinging the handle along an arc about the incision from its measured position
    (``action="hand"``); the episode now ends there as a failure."""
    def arc(obs):
        th = np.arctan2(obs[1], obs[2])  # the measured wrist's angle from the vertical, y-z plane
        return np.array([0.0, np.cos(th), -np.sin(th)])

    for action, policy in (("tip", lambda obs: np.array([0.0, 1.0, 1.0])), ("hand", arc)):
        env = HapticWall(action=action)
        obs, _ = env.reset(seed=3)
        total, te, info = 0.0, False, {}
        for _ in range(1000):
            obs, r, te, tr, info = env.step(policy(obs.astype(np.float64)))
            total += r
            if te or tr:
                break
        assert te and info["ending"] == "inside-body" and info["is_success"] is False, (action, info)
        wrist, fulcrum = info["true_wrist"], info["true_fulcrum"]
        assert wrist[2] <= fulcrum[2] + 1e-3, (action, wrist)  # at the skin plane (z up), or under
        assert 0.0 < info["insertion_depth"] < 0.4, (action, info["insertion_depth"])
        # The failure's -10 (a few cm slid on the way may have earned a point or two).
        assert info["reward_ending"] == -10.0 and total < -5.0, (action, total)


def test_sliding_above_the_wall_earns_nothing():
    """The v0 hack: a sideways push that never touches the wall (v0 paid +357.7 for it)."""
    env = HapticWall()
    # Lift the tip 2 cm (1 s), then slide it sideways for 9 s.
    total, info, te, tr = play(env, lambda k: np.array([0.0, 0.0, 0.2]) if k < 50 else np.array([0.0, 0.2, 0.0]), steps=500)
    assert info["penetration"] < -0.005, info["penetration"]
    assert info["slid"] < 0.005 and total < 0.5, (info["slid"], total)


def test_pushing_through_the_wall_is_a_failure():
    env = HapticWall(action="force", max_force=200.0)
    total, info, te, _ = play(env, lambda k: np.array([0.0, 0.0, -1.0]))
    assert te and info["ending"] == "breakthrough" and info["penetration"] > 0.01, info
    assert total < -10.0, total


def test_standing_still_earns_nothing():
    env = HapticWall(max_episode_steps=250)
    total, info, te, tr = play(env, lambda k: np.zeros(3))
    assert tr and not te and abs(total) < 0.5, (total, info)


def test_the_scripted_subject_scores_better_than_every_hack():
    env = HapticWall(scripted=True, max_episode_steps=2000)
    total, info, te, _ = play(env, lambda k: np.zeros(3))
    # The subject slides 2 cm/s to full insertion or until the contact feels unsafe (Fig. 3e):
    # either way it slides more than 20 cm in contact.
    assert te and info["ending"] in ("success", "unsafe"), info
    assert info["slid"] > 0.2 and total > 10.0, (info["slid"], total)


def test_circle_reward_is_the_error_the_estimate_loses():
    env = FulcrumCircle(max_episode_steps=100)
    obs, info = env.reset(seed=3)
    e0 = info["error"]
    total = 0.0
    for k in range(100):
        phase = 2 * np.pi * k / 50  # a circle in 1 s at 50 Hz
        _, r, te, tr, info = env.step(np.array([0.5 * np.cos(phase), 0.5 * np.sin(phase), 0.0]))
        total += r
    assert tr and not te
    assert total == pytest.approx(1e3 * (e0 - info["error"]), abs=1e-6)
    assert info["error"] < 0.01, "2 s of circling: the EKF within 10 mm"
    assert info["is_success"] == (info["error"] <= 0.002)


def _splitmix(base: int) -> int:
    """Environment 0's first seed in a vector env seeded with `base` (stats::run_seed(base, 0, 0))."""
    m = 2**64 - 1
    z = base & m
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
    return z ^ (z >> 31)


def test_circle_success_is_the_same_through_gym_make_built_directly_and_vectorised():
    """The bug users hit: at the time limit with the error within 2 mm, ``is_success`` was False
    through ``gym.make`` (Gymnasium's TimeLimit truncated an episode the env, built with 1e8
    steps, did not consider over) and True built directly. Same seed, same actions, same verdict
    on every step, whoever truncates the episode."""
    def circle(k):
        phase = 2 * np.pi * k / 50  # a circle in 1 s at 50 Hz
        return np.array([0.5 * np.cos(phase), 0.5 * np.sin(phase), 0.0], dtype=np.float32)

    seed = _splitmix(7)
    made = gym.make("fulcrum/FulcrumCircle-v1")
    direct = FulcrumCircle()
    runs = {}
    for name, env in (("gym.make", made), ("direct", direct)):
        env.reset(seed=seed)
        verdicts = []
        for k in range(10_000):
            _, _, te, tr, info = env.step(circle(k))
            verdicts.append((info["is_success"], info["error"]))
            if te or tr:
                break
        assert tr and not te and k + 1 == 500, (name, k, te, tr)
        runs[name] = verdicts
    assert runs["gym.make"] == runs["direct"]
    last_ok, last_error = runs["direct"][-1]
    assert last_error <= 0.002 and last_ok is True, (last_ok, last_error)
    # On every step the verdict is the rule's: no failure ending and the error within 2 mm.
    assert all(ok == (e <= 0.002) for ok, e in runs["direct"])
    venv = FulcrumCircleVector(num_envs=1, seed=7)
    venv.reset(seed=7)
    for k in range(500):
        _, _, te, tr, infos = venv.step(circle(k)[None, :])
        assert (bool(infos["is_success"][0]), float(infos["error"][0])) == runs["direct"][k], k
    assert tr[0] and not te[0]


def test_control_rate():
    fast = HapticWall(control_hz=1000)
    slow = HapticWall(control_hz=25)
    assert (fast.physics_steps_per_action, slow.physics_steps_per_action) == (1, 40)
    assert slow.max_steps == 500 and fast.max_steps == 20000
    for hz in (0.0, 3.0, 2000.0, 0.5):
        with pytest.raises(ValueError, match=f"control_hz = {hz:g}"):
            HapticWall(control_hz=hz)
    # A divisor of 1 kHz, but 1e12 physics steps per env step: refused, its bound said.
    with pytest.raises(ValueError, match=r"control_hz = 1e-9 .*in \[1, 1000\] Hz"):
        HapticWall(control_hz=1e-9)


def test_pickle_env_and_scene_round_trip():
    scene = fulcrum.Scene.load(SCENES / "haptic-wall.toml")
    scene.set("body_wall.lateral.stiffness", 2500.0)
    back = pickle.loads(pickle.dumps(scene))
    assert back.to_toml() == scene.to_toml() and back.path == scene.path
    env = HapticWall(scene, max_episode_steps=40, control_hz=25)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.max_steps == 40 and clone.physics_steps_per_action == 40
    assert clone.scene.get("body_wall.lateral.stiffness") == 2500.0
    a, ra, _ = rollout(env, 9, slide, 40)
    b, rb, _ = rollout(clone, 9, slide, 40)
    assert a.tobytes() == b.tobytes() and ra.tobytes() == rb.tobytes()
    venv = pickle.loads(pickle.dumps(HapticWallVector(num_envs=2, seed=3, max_episode_steps=5)))
    assert venv.num_envs == 2 and venv.max_steps == 5


def test_async_vector_env_matches_the_single_env():
    envs = gym.make_vec("fulcrum/HapticWall-v1", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "spawn"})
    obs, _ = envs.reset(seed=[4, 5])
    actions = np.tile(np.array([0.0, 0.3, -0.05], dtype=np.float32), (2, 1))
    for _ in range(10):
        obs, rewards, te, tr, infos = envs.step(actions)
    envs.close()
    single, _, _ = rollout(HapticWall(), 4, slide, 10)
    assert obs[0].tobytes() == single[-1].tobytes()
    assert "true_tip" in infos and infos["true_tip"].shape == (2, 3)


def test_render_draws_the_scene():
    env = HapticWall(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    # The shaft (blue), the true tip (green) and the incision (black) are on the picture.
    colors = {tuple(c) for c in img.reshape(-1, 3)}
    assert {(40, 90, 200), (20, 160, 40), (0, 0, 0), (150, 150, 150)} <= colors


def test_record_mode_writes_each_episode_and_never_over_another(tmp_path):
    rec = tmp_path / "rec"
    env = HapticWall(record=rec, max_episode_steps=5)
    assert rec.is_dir(), "the folder is made when the env is"
    other = pickle.loads(pickle.dumps(env))  # a copy recording into the same folder
    for e in (env, other):
        for seed in (0, 1):
            e.reset(seed=seed)
            for _ in range(5):
                e.step(np.zeros(3))
        e.close()
    files = sorted(p.name for p in rec.iterdir())
    assert files == [f"haptic-wall-episode-{k:04}.rrd" for k in range(4)], files
    assert all((rec / f).stat().st_size > 1000 for f in files)
    (tmp_path / "a-file").write_text("")
    with pytest.raises(OSError, match="a-file"):
        HapticWall(record=tmp_path / "a-file" / "rec")


def test_vector_env_equals_single_envs_and_autoresets():
    n = 3
    venv = gym.make_vec("fulcrum/HapticWall-v1", num_envs=n, vectorization_mode="vector_entry_point",
                        max_episode_steps=8)
    assert isinstance(venv.unwrapped, HapticWallVector)
    obs, infos = venv.reset(seed=11)
    assert obs.shape == (n, venv.single_observation_space.shape[0]) and obs.dtype == np.float32
    actions = np.tile(np.array([0.0, 0.3, -0.05]), (n, 1))
    batch = [obs]
    for _ in range(8):
        obs, rewards, te, tr, infos = venv.step(actions)
        batch.append(obs)
    assert tr.all() and not te.any()
    # Gymnasium 1.x vector infos: arrays with `_key` masks; is_success where an episode ended.
    assert infos["_is_success"].all() and not infos["is_success"].any()
    assert infos["true_tip"].shape == (n, 3) and infos["_true_tip"].all()
    again = HapticWallVector(num_envs=n, seed=11, max_episode_steps=8)
    o2, _ = again.reset(seed=11)
    for _ in range(8):
        o2, *_ = again.step(actions)
    assert o2.tobytes() == batch[-1].tobytes(), "same seed, same bits"
    # Next-step autoreset: the step after the last returns the next episode's first observation.
    obs, rewards, te, tr, infos = venv.step(actions)
    assert (rewards == 0.0).all() and not (te | tr).any()
    assert (infos["env_steps"] == 0).all()


def test_vector_threads_give_the_same_bits_through_staggered_autoresets():
    """The caller and the helpers share each batch (which thread steps a world changes from
    step to step): the outcome must not depend on it, on one thread, one per core or three.
    Five worlds pushed into the wall with different forces end their episodes at different
    steps and are autoreset while the others keep stepping."""
    n = 5
    envs = [HapticWallVector(num_envs=n, action="force", max_force=200.0, parallel=p, warm_start=False,
                             control_hz=1000.0) for p in (False, True, 3)]
    assert envs[0].threads == 1 and envs[2].threads == 3
    assert 1 <= envs[1].threads <= min(len(os.sched_getaffinity(0)), n)
    push = np.zeros((n, 3))
    push[:, 0] = np.linspace(-0.01, 0.01, n)
    push[:, 2] = -np.linspace(0.2, 1.0, n)
    outs = [[e.reset(seed=21)[0]] for e in envs]
    ended = np.zeros(n, dtype=int)
    first_end = np.full(n, -1)
    for k in range(300):
        for env, out in zip(envs, outs):
            obs, rewards, te, tr, _ = env.step(push)
            out.append(np.concatenate([obs.ravel(), rewards, te, tr]))
        done = te | tr
        ended += done
        first_end[(first_end < 0) & done] = k
    one = b"".join(o.tobytes() for o in outs[0])
    assert all(b"".join(o.tobytes() for o in out) == one for out in outs[1:])
    assert (ended >= 2).sum() >= 3, f"episodes ended per world: {ended}"
    assert len(set(first_end[first_end >= 0])) >= 3, f"first ends: {first_end}"


def _two_threads_stepping(step) -> list[str]:
    import threading

    errors: list[str] = []

    def hammer():
        for _ in range(200):
            try:
                step()
            except RuntimeError as e:
                errors.append(str(e))
                return

    threads = [threading.Thread(target=hammer) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return errors


def test_a_vector_env_used_from_two_threads_says_so():
    v = HapticWallVector(num_envs=2, parallel=False)
    v.reset(seed=0)
    errors = _two_threads_stepping(lambda: v.step(np.zeros((2, 3))))
    assert errors and "another thread" in errors[0], errors


def test_an_env_used_from_two_threads_says_so():
    # (PyO3's own borrow check said only "Already borrowed".)
    env = HapticWall(max_episode_steps=100_000)
    env.reset(seed=0)
    errors = _two_threads_stepping(lambda: env.step(np.zeros(3, dtype=np.float32)))
    assert errors and all("another thread" in e for e in errors), errors


def test_bad_env_arguments_are_named_as_passed():
    for make, name in [
        (lambda: HapticWall(max_force=-1.0), "max_force = -1"),
        (lambda: HapticWallVector(num_envs=2, max_force=5000.0), "max_force = 5000"),
        (lambda: HapticWall(max_speed=0.0), "max_speed = 0"),
        (lambda: HapticWall(action="velocity"), "action = \"velocity\""),
        (lambda: HapticWall(max_episode_steps=0), "max_episode_steps = 0"),
        (lambda: HapticWall(rewards={"progress": 1.0}), "rewards\\[\"progress\"\\]"),
        (lambda: HapticWall(rewards={"contact_low": 0.01}), "contact_low"),
        (lambda: HapticWall(rewards={"breakthrough": 1e300}), "breakthrough.. = 1e300"),
        (lambda: HapticWall(rewards={"success": float("nan")}), "success.. = NaN"),
        (lambda: HapticWall(render_mode="human"), "render_mode = 'human'"),
        (lambda: HapticWall(render_mode="rerun"), "render_mode = 'rerun'"),
        (lambda: HapticWall(max_episode_steps=-1), "max_episode_steps = -1"),
        (lambda: HapticWallVector(num_envs=2, seed=-1), "seed = -1"),
        (lambda: HapticWall(_short_scene()), "before the scripted subject's slide"),
        (lambda: FulcrumCircle(max_offset=2.0), "max_offset = 2"),
        (lambda: FulcrumCircle(estimator="kalman"), "estimator = \"kalman\""),
        (lambda: FulcrumCircleVector(num_envs=2, max_offset=0.0), "max_offset = 0"),
        (lambda: HapticWall(SCENES / "circle.toml"), "virtual_wall"),
        (lambda: HapticWallVector(num_envs=0), "num_envs = 0"),
        (lambda: HapticWallVector(num_envs=2, parallel=0), "parallel = 0"),
        (lambda: HapticWallVector(num_envs=2, parallel="yes"), "parallel = 'yes'"),
        (lambda: HapticWallVector(num_envs=2, parallel=1.5), "parallel = 1.5"),
    ]:
        with pytest.raises(ValueError, match=name):
            make()
    for make, name in [
        (lambda: HapticWall(control_hz="50"), "control_hz must be a number"),
        (lambda: HapticWall(max_episode_steps=True), "max_episode_steps must be an int"),
        (lambda: HapticWall(action=1), "action must be a str"),
        (lambda: HapticWall(warm_start=0), "warm_start must be True or False"),
        (lambda: HapticWall(record=42), "record must be a folder"),
        (lambda: HapticWall(rewards=[1]), "rewards must be a dict"),
        (lambda: HapticWall(scene=3), "scene must be a fulcrum.Scene or a path"),
    ]:
        with pytest.raises(TypeError, match=name):
            make()
    v = HapticWallVector(num_envs=2)
    v.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        v._core.step(np.zeros((3, 3)))
    for wrong in (np.zeros((3, 2)), np.zeros(6)):
        with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
            v.step(wrong)
    with pytest.raises(ValueError, match="action = NaN"):
        v.step(np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="action = inf"):
        HapticWall().step(np.array([np.inf, 0, 0]))
    env = HapticWall()
    env.reset(seed=0)
    with pytest.raises(TypeError, match="action must be 3 numbers"):
        env.step("abc")
    with pytest.raises(ValueError, match="3 components, got 2"):
        env.step(np.zeros(2, dtype=np.float32))
    # float32, float64 and a list give the same step.
    outs = []
    for a in (np.full(3, 0.25, dtype=np.float32), np.full(3, 0.25), [0.25, 0.25, 0.25]):
        env.reset(seed=4)
        outs.append(env.step(a)[0].tobytes())
    assert outs[0] == outs[1] == outs[2]


def _short_scene():
    scene = fulcrum.Scene.load(SCENES / "haptic-wall.toml")
    scene.set("duration", 1.0)
    return scene


def test_a_rejected_vector_step_changes_no_world_s_seeds():
    """Found by an adversarial trial: a NaN action rejected while another world was due for
    its autoreset still moved that world's episode count on (its later seeds changed)."""
    a, b = (HapticWallVector(num_envs=2, max_episode_steps=2, seed=5) for _ in range(2))
    for v in (a, b):
        v.reset(seed=5)
        v.step(np.zeros((2, 3)))
        v.step(np.zeros((2, 3)))  # both episodes end: the next step resets them
    bad = np.zeros((2, 3))
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="action = NaN"):
        a.step(bad)
    oa = a.step(np.zeros((2, 3)))[0]
    ob = b.step(np.zeros((2, 3)))[0]
    assert oa.tobytes() == ob.tobytes()


def test_an_env_keeps_the_scene_it_was_built_with():
    scene = fulcrum.Scene.load(SCENES / "haptic-wall.toml")
    env = HapticWall(scene)
    scene.set("virtual_wall.depth_below_incision", 0.05)
    clone = pickle.loads(pickle.dumps(env))
    assert env.scene.get("virtual_wall.depth_below_incision") == 0.075
    assert clone.scene.get("virtual_wall.depth_below_incision") == 0.075


def test_a_failed_autoreset_is_an_error_naming_the_file_and_the_vector_recovers(tmp_path):
    """Worlds are built again from the scene's files on reset: if the URDF vanishes mid-run the
    reset fails. The step says which file, every other world's outcome is still recorded, and
    once the file is back the failed world is built again on the next step."""
    import shutil

    (tmp_path / "scenes").mkdir()
    (tmp_path / "urdf").mkdir()
    shutil.copy(SCENES / "haptic-wall.toml", tmp_path / "scenes")
    urdf = tmp_path / "urdf" / "achilles.urdf"
    shutil.copy(SCENES.parent / "urdf" / "achilles.urdf", urdf)
    v = HapticWallVector(num_envs=3, scene=str(tmp_path / "scenes" / "haptic-wall.toml"),
                         action="force", max_force=200.0)
    v.reset(seed=2)
    push = np.zeros((3, 3))
    push[0, 2] = -1.0  # only world 0 breaks through and ends its episode
    for _ in range(50):
        _, _, te, tr, _ = v.step(push)
        if te[0] or tr[0]:
            break
    assert te[0] and not (te[1:] | tr[1:]).any()
    urdf.rename(urdf.with_suffix(".gone"))
    with pytest.raises(fulcrum.SceneError, match="achilles.urdf: cannot read the URDF") as e:
        v.step(push)  # world 0's autoreset
    assert str(e.value.file).endswith("haptic-wall.toml")
    urdf.with_suffix(".gone").rename(urdf)
    obs, rewards, te, tr, infos = v.step(push)  # world 0 built again, the others step on
    assert rewards[0] == 0.0 and not te[0] and infos["env_steps"][0] == 0
    assert infos["t"][1] > infos["t"][0] or infos["env_steps"][1] > 0


def test_bundled_scenes_are_every_scene_of_the_repository(tmp_path, monkeypatch):
    on_disk = sorted(p.stem for p in SCENES.glob("*.toml"))
    assert sorted(fulcrum.bundled_scenes()) == on_disk
    monkeypatch.delenv("FULCRUM_DATA_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    path = fulcrum.bundled_scene("haptic-rigid")
    assert str(path).startswith(str(tmp_path / "cache" / "fulcrum"))
    data = path.parents[1]
    assert (data / "urdf" / "achilles.urdf").is_file() and (data / "scenes" / "walls" / "soft.toml").is_file()
    assert (data.stat().st_mode & 0o777) == 0o700, oct(data.stat().st_mode)
    fulcrum.Scene.load(path)  # loads where it was written
    # A scene's mesh fixtures come with it (haptic-organs.toml's liver, from assets/meshes).
    organs = fulcrum.Scene.load(fulcrum.bundled_scene("haptic-organs"))
    assert organs.get("fixtures.2.name") == "liver"
    assert (data / "assets" / "meshes" / "liver.obj").is_file()


def test_gym_make_with_the_module_prefix_needs_no_import():
    import subprocess
    import sys

    code = (
        "import gymnasium as gym, numpy as np\n"
        "env = gym.make('fulcrum:fulcrum/HapticWall-v1')\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(obs.shape, env.step(np.zeros(3, dtype=np.float32))[1])\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("(57,)"), r.stdout


def test_stable_baselines3_subproc_vec_env_with_a_scene_in_env_kwargs():
    """SB3 is an optional extra (`pip install "./crates/fulcrum-py[rl]"`): skipped without it."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    for env_id in IDS + V2:
        env = gym.make(env_id).unwrapped  # (a -v1 id: the registry's note that -v2 exists)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            sb3_check_env(env)
    scene = fulcrum.Scene.load(SCENES / "haptic-wall.toml")
    scene.set("virtual_wall.stiffness", 1500.0)
    venv = make_vec_env("fulcrum/HapticWall-v1", n_envs=2, vec_env_cls=SubprocVecEnv,
                        env_kwargs={"scene": scene, "max_episode_steps": 3},
                        vec_env_kwargs={"start_method": "spawn"})
    venv.reset()
    for _ in range(3):
        obs, rewards, dones, infos = venv.step(np.zeros((2, 3), dtype=np.float32))
    venv.close()
    assert dones.all() and all("is_success" in i for i in infos)
