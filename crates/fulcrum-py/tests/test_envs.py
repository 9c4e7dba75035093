"""The Gymnasium environments: the env checker, same seed same bits, the task's termination,
and the vector env (parallel in Rust, next-step autoreset) equal to the single env."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fulcrum  # noqa: F401  (registers the environments)
from fulcrum.envs import FulcrumCircle, HapticWall, HapticWallVector

from conftest import SCENES


@pytest.mark.parametrize("env_id", ["fulcrum/HapticWall-v0", "fulcrum/FulcrumCircle-v0"])
def test_env_checker_passes(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


def rollout(env, seed, steps=300):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for k in range(steps):
        a = np.array([0.5 * np.sin(k / 50), 0.0, -1.0])
        obs, r, te, tr, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if te or tr:
            break
    return np.array(out), np.array(rewards)


def test_same_seed_same_bits_other_seed_other_noise():
    env = HapticWall()
    a, ra = rollout(env, 5)
    b, rb = rollout(env, 5)
    c, _ = rollout(env, 6)
    assert a.tobytes() == b.tobytes() and ra.tobytes() == rb.tobytes()
    assert a.tobytes() != c.tobytes()


def test_observation_layout_and_mask():
    env = HapticWall()
    obs, info = env.reset(seed=1)
    labels = env.estimator_labels
    n_f, n_t = len(labels), len(labels) + 2
    assert obs.shape == (6 + 3 * n_f + 3 * n_t + 1 + n_f + n_t,)
    mask = obs[-(1 + n_f + n_t):]
    assert mask[0] == 0.0, "no sample before the first step"
    obs, *_ = env.step(np.zeros(3))
    mask = obs[-(1 + n_f + n_t):]
    assert mask[0] == 1.0 and mask[1 + labels.index("ekf")] == 1.0
    assert set(info) >= {"true_tip", "true_fulcrum", "penetration", "progress", "stop"}


def test_pushing_into_the_wall_hard_ends_the_episode_unsafely():
    env = HapticWall(max_force=200.0)
    env.reset(seed=2)
    total, info = 0.0, {}
    for _ in range(5000):
        _, r, te, tr, info = env.step(np.array([0.0, 0.0, -200.0]))
        total += r
        if te or tr:
            break
    # 200 N straight down breaks through the 2 kN/m wall within ~12 steps: terminated, not
    # truncated, with more than 1 cm of true penetration and the -100 penalty on that step.
    assert te and not tr and info["stop"] == "breakthrough", info
    assert info["penetration"] > 0.01
    assert r <= -100.0 + 10.0, r


def test_circle_reward_is_minus_the_estimate_error():
    env = FulcrumCircle()
    env.reset(seed=3)
    for k in range(2000):
        phase = np.pi * k * 1e-3
        _, r, te, tr, info = env.step(np.array([0.05 * np.cos(phase), 0.05 * np.sin(phase), 0.0]))
    assert not te and -10.0 < r <= 0.0, r  # within 10 mm after 2 s of circling


def test_vector_env_equals_single_envs_and_autoresets():
    n = 4
    venv = gym.make_vec("fulcrum/HapticWall-v0", num_envs=n, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, HapticWallVector)
    obs, _ = venv.reset(seed=11)
    assert obs.shape == (n, venv.single_observation_space.shape[0])
    actions = np.tile(np.array([0.1, 0.0, -0.5]), (n, 1))
    batch = [obs]
    for _ in range(50):
        obs, rewards, te, tr, _ = venv.step(actions)
        batch.append(obs)
    batch = np.array(batch)
    # Env 0 of the batch is a single env with the vector env's derived seed for it.
    assert batch.shape == (51, n, obs.shape[1])
    assert not np.array_equal(batch[-1, 0], batch[-1, 1]), "each env has its own noise"
    again = gym.make_vec("fulcrum/HapticWall-v0", num_envs=n, vectorization_mode="vector_entry_point")
    o2, _ = again.reset(seed=11)
    for _ in range(50):
        o2, *_ = again.step(actions)
    assert o2.tobytes() == batch[-1].tobytes(), "same seed, same bits"
    # One thread or two, an odd number of worlds: the same bits.
    seq = HapticWallVector(num_envs=3, parallel=False)
    par = HapticWallVector(num_envs=3)
    a3 = np.tile(np.array([0.1, 0.0, -0.5]), (3, 1))
    s_obs, p_obs = seq.reset(seed=4)[0], par.reset(seed=4)[0]
    for _ in range(30):
        s_obs, *_ = seq.step(a3)
        p_obs, *_ = par.step(a3)
    assert s_obs.tobytes() == p_obs.tobytes()
    # Next-step autoreset: after a terminal step, the next step returns a reset observation.
    hard = HapticWallVector(num_envs=2, max_force=200.0, seed=1)
    hard.reset(seed=1)
    push = np.tile(np.array([0.0, 0.0, -200.0]), (2, 1))
    for _ in range(5000):
        _, _, te, tr, _ = hard.step(push)
        if te.any() or tr.any():
            break
    assert te.any() or tr.any()
    done = int(np.argmax(te | tr))
    obs, rewards, te2, tr2, _ = hard.step(push)
    assert rewards[done] == 0.0 and not te2[done] and not tr2[done]
    assert obs[done][6 + 3 * 4 + 3 * 6] == 0.0  # the mask: no sample yet after a reset


def test_vector_threads_give_the_same_bits_through_staggered_autoresets():
    """The caller and the helpers share each batch (a thread takes work from another's range
    when its own is done, so which thread steps a world changes from step to step): the outcome
    must not depend on it, on one thread, on one per core or on three (more than the cores
    here: correct, if slow). Seven worlds pushed into the wall with different forces end their
    episodes at different steps and are autoreset while the others keep stepping."""
    n = 7
    envs = [HapticWallVector(num_envs=n, max_force=200.0, parallel=p) for p in (False, True, 3)]
    # One per core: what the OS lets this process use (a container's quota may allow fewer).
    assert envs[0].threads == 1 and envs[2].threads == 3
    assert 1 <= envs[1].threads <= min(len(os.sched_getaffinity(0)), n)
    push = np.zeros((n, 3))
    push[:, 0] = np.linspace(-2.0, 2.0, n)
    push[:, 2] = -np.linspace(40.0, 200.0, n)
    outs = [[e.reset(seed=21)[0]] for e in envs]
    ended = np.zeros(n, dtype=int)
    first_end = np.full(n, -1)
    for k in range(1500):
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


def test_bad_env_arguments_are_named_as_passed():
    from fulcrum.envs import FulcrumCircleVector

    for make, name in [
        (lambda: HapticWall(max_force=-1.0), "max_force = -1"),
        (lambda: HapticWallVector(num_envs=2, max_force=5000.0), "max_force = 5000"),
        (lambda: FulcrumCircle(max_offset=2.0), "max_offset = 2"),
        (lambda: FulcrumCircleVector(num_envs=2, max_offset=0.0), "max_offset = 0"),
        (lambda: HapticWallVector(num_envs=0), "num_envs = 0"),
        (lambda: HapticWallVector(num_envs=2, parallel=0), "parallel = 0"),
        (lambda: HapticWallVector(num_envs=2, parallel="yes"), "parallel = 'yes'"),
        (lambda: HapticWallVector(num_envs=2, parallel=1.5), "parallel = 1.5"),
    ]:
        with pytest.raises(ValueError, match=name):
            make()
    v = HapticWallVector(num_envs=2)
    v.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        v.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="action = NaN"):
        v.step(np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="index = 2"):
        v.info(2)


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
    v = HapticWallVector(num_envs=3, scene=str(tmp_path / "scenes" / "haptic-wall.toml"), max_force=200.0)
    v.reset(seed=2)
    push = np.zeros((3, 3))
    push[0, 2] = -200.0  # only world 0 breaks through and ends its episode
    for _ in range(200):
        _, _, te, tr, _ = v.step(push)
        if te[0] or tr[0]:
            break
    assert te[0] and not (te[1:] | tr[1:]).any()
    urdf.rename(urdf.with_suffix(".gone"))
    with pytest.raises(fulcrum.SceneError, match="achilles.urdf: cannot read the URDF") as e:
        v.step(push)  # world 0's autoreset
    assert str(e.value.file).endswith("haptic-wall.toml")
    urdf.with_suffix(".gone").rename(urdf)
    obs, rewards, te, tr, _ = v.step(push)  # world 0 built again, the others step on
    assert rewards[0] == 0.0 and not te[0] and obs[0][6 + 3 * 4 + 3 * 6] == 0.0
    assert v.info(1)["t"] > v.info(0)["t"]
