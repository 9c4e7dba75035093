"""Agreement with MuJoCo on the same arm (issue 25 item 4).

A fulcrum run of `scenes/circle.toml` (rapier, closed loop: the impedance controller drives the
wrist round the paper's circle) records its joint torques step by step. MuJoCo then builds the same
URDF with the same base pose, gravity, joint damping and dry friction, starts from the same state
(the start pose, at rest) and is driven by the same torques, open loop, for 1 s. Its joint angles
and tip path are compared with fulcrum's.

Two cases: the free arm (the body wall switched off: the passive wrist swings as the arm moves) and
the arm in the trocar (the scene's body wall: a 2 kN/m lateral spring-damper at the incision and
the seal's axial friction, applied in MuJoCo as the same forces at the same crossing point).

The tolerance. The two engines integrate differently: rapier's semi-implicit (symplectic) Euler on
its reduced-coordinate multibody, in f32, the trocar spring implicit in its joint; MuJoCo's
`implicitfast` (implicit in the joint damping) in f64, the trocar force explicit from the state at
the start of each substep (as fulcrum's explicit part is). Both are first-order in the step h, so
each is off the continuous solution by O(h), with different constants. The continuous solution is
taken as MuJoCo at h/20 (its own error at h/20 is measured as MuJoCo(h/10) − MuJoCo(h/20) and is
a tenth of the difference below); each engine's error at h is its distance from it. fulcrum passes
when its error is within a few times MuJoCo's own error at the same h (the factor, with the numbers
measured, in each test): a real disagreement — a wrong inertia, a torque on the wrong joint, a
sign, a missing Coriolis term — is orders of magnitude above that, and does not shrink with h.
`MuJoCo` is an optional extra (`pip install "fulcrum[mujoco]"`); `bash tests/python` installs it
and sets FULCRUM_REQUIRE_MUJOCO=1, so there these tests run or fail, never skip.
"""

from __future__ import annotations

import math
import os
import tomllib

import numpy as np
import pytest

import fulcrum
from conftest import REPO, SCENES

if os.environ.get("FULCRUM_REQUIRE_MUJOCO") == "1":
    import mujoco  # noqa: F401  (a missing package fails here, in the test command)
else:
    mujoco = pytest.importorskip("mujoco")

SECONDS = 1.0


def scene_file(name: str) -> dict:
    with open(SCENES / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def fulcrum_run(scene: fulcrum.Scene, seconds: float) -> dict[str, np.ndarray]:
    """Joint angles (after each step, the start first), the torques of each step and the tip."""
    world = fulcrum.World(scene)
    assert np.all(world.joint_velocities == 0.0), "a fulcrum world starts at rest"
    q = [world.joint_positions.copy()]
    tau, tip = [], []
    steps = round(seconds / world.dt)
    for _ in range(steps):
        r = world.step()
        tau.append(r.torques)
        q.append(world.joint_positions.copy())
        tip.append(r.true_tip)
    return {
        "names": world.joint_names,
        "dt": world.dt,
        "q": np.array(q),
        "tau": np.array(tau),
        "tip": np.array(tip),
    }


def rpy_quat(rpy_deg) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) as a MuJoCo quaternion (w, x, y, z)."""
    out = np.zeros(4)
    mujoco.mju_euler2Quat(out, np.radians(rpy_deg), "XYZ")
    return out


class MujocoArm:
    """The scene's arm in MuJoCo: its URDF, base pose and gravity; contacts off (fulcrum's arm has
    no colliders)."""

    def __init__(self, scene: dict, h: float):
        robot = scene["robot"]
        spec = mujoco.MjSpec.from_file(str((SCENES / robot["urdf"]).resolve()))
        base_pos = np.array(robot.get("base_position", [0.0, 0.0, 0.0]))
        base_quat = rpy_quat(robot.get("base_rpy_deg", [0.0, 0.0, 0.0]))
        # MuJoCo fuses the URDF's fixed root into the world: its children carry the base pose.
        for body in spec.worldbody.bodies:
            pos = np.zeros(3)
            mujoco.mju_rotVecQuat(pos, np.array(body.pos), base_quat)
            quat = np.zeros(4)
            mujoco.mju_mulQuat(quat, base_quat, np.array(body.quat))
            body.pos = base_pos + pos
            body.quat = quat
        self.model = spec.compile()
        m = self.model
        m.opt.timestep = h
        m.opt.gravity[:] = scene.get("gravity", [0.0, 0.0, -9.81])
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        self.data = mujoco.MjData(m)
        self.instrument = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, robot["instrument_link"])
        self.axis_link = np.array(robot.get("instrument_axis", [0.0, 0.0, -1.0]), dtype=float)
        self.length = float(robot["instrument_length"])
        self.jacp = np.zeros((3, m.nv))

    def dof(self, joint: str) -> int:
        j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        assert j >= 0, joint
        return int(self.model.jnt_dofadr[j])

    def qpos_index(self, joint: str) -> int:
        j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        return int(self.model.jnt_qposadr[j])

    def shaft(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.data
        wrist = d.xpos[self.instrument].copy()
        direction = d.xmat[self.instrument].reshape(3, 3) @ self.axis_link
        return wrist, direction / np.linalg.norm(direction)

    def tip(self) -> np.ndarray:
        wrist, direction = self.shaft()
        return wrist + self.length * direction

    def wall_force(self, wall: dict | None, incision: np.ndarray) -> np.ndarray:
        """The scene's linear body wall as generalized forces: −k·offset − c·lateral velocity at the
        crossing point, and the seal's axial friction there (fulcrum's `linear` and
        `axial_friction` models, from the state at the start of the substep)."""
        if wall is None:
            return np.zeros(self.model.nv)
        wrist, direction = self.shaft()
        crossing = wrist + direction * np.dot(incision - wrist, direction)
        mujoco.mj_jac(self.model, self.data, self.jacp, None, crossing, self.instrument)
        v = self.jacp @ self.data.qvel
        v_axial = float(v @ direction)
        lateral = wall["lateral"]
        force = -lateral["stiffness"] * (crossing - incision) - lateral["damping"] * (v - v_axial * direction)
        friction = wall.get("axial_friction")
        if friction:
            vs = friction.get("stick_velocity", 0.0)
            coulomb = friction["coulomb"] * (math.tanh(v_axial / vs) if vs > 0 else math.copysign(1.0, v_axial))
            force -= direction * (coulomb + friction.get("viscous", 0.0) * v_axial)
        return self.jacp.T @ force

    def replay(self, run: dict, actuated: list[str], wall: dict | None, substeps: int) -> dict:
        """From fulcrum's start state at rest, fulcrum's torques held over each control period."""
        d = self.data
        names = run["names"]
        qadr = [self.qpos_index(n) for n in names]
        d.qpos[qadr] = run["q"][0]
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.model, d)
        dofs = [self.dof(n) for n in actuated]
        incision = np.zeros(3)
        q, tip = [d.qpos[qadr].copy()], []
        for tau in run["tau"]:
            for _ in range(substeps):
                d.qfrc_applied[:] = self.wall_force(wall, incision)
                d.qfrc_applied[dofs] += tau
                mujoco.mj_step(self.model, d)
            q.append(d.qpos[qadr].copy())
            tip.append(self.tip())
        return {"q": np.array(q), "tip": np.array(tip)}


def compare(scene_name: str, scene: fulcrum.Scene, wall: dict | None) -> dict[str, float]:
    raw = scene_file(scene_name)
    run = fulcrum_run(scene, SECONDS)
    substeps = int(raw.get("physics_substeps", 1))
    h = run["dt"] / substeps
    actuated = raw["robot"]["actuated"]

    def at(refine: int) -> dict:
        arm = MujocoArm(raw, h / refine)
        return arm.replay(run, actuated, wall, substeps * refine)

    mj, fine, finest = at(1), at(10), at(20)

    def err(a: dict, b: dict) -> tuple[float, float]:
        return float(np.max(np.abs(a["q"] - b["q"]))), float(np.max(np.linalg.norm(a["tip"] - b["tip"], axis=1)))

    out = {}
    out["fulcrum_q"], out["fulcrum_tip"] = err(run, finest)
    out["mujoco_q"], out["mujoco_tip"] = err(mj, finest)
    out["reference_q"], out["reference_tip"] = err(fine, finest)
    out["between_q"], out["between_tip"] = err(run, mj)
    print(scene_name, {k: f"{v:.3g}" for k, v in out.items()})
    return out


def test_the_free_arm_follows_the_same_torques_as_in_mujoco():
    scene = fulcrum.Scene.load(SCENES / "circle.toml")
    scene.set("body_wall.lateral.stiffness", 0.0)
    scene.set("body_wall.lateral.damping", 0.0)
    scene.set("body_wall.axial_friction.coulomb", 0.0)
    scene.set("body_wall.axial_friction.viscous", 0.0)
    e = compare("circle", scene, None)
    # The reference is converged far below the engines' errors (a tenth of MuJoCo's at h).
    assert e["reference_q"] < 0.2 * e["mujoco_q"], e
    # fulcrum (rapier, f32) is as far from the continuous solution as a first-order integrator at
    # the same step: within 3× MuJoCo's own error.
    assert e["fulcrum_q"] < 3.0 * e["mujoco_q"], e
    assert e["fulcrum_tip"] < 3.0 * e["mujoco_tip"], e


def test_the_arm_in_the_trocar_follows_the_same_torques_as_in_mujoco():
    scene = fulcrum.Scene.load(SCENES / "circle.toml")
    raw = scene_file("circle")
    e = compare("circle", scene, raw["body_wall"])
    assert e["reference_q"] < 0.2 * e["mujoco_q"], e
    assert e["fulcrum_q"] < 3.0 * e["mujoco_q"], e
    assert e["fulcrum_tip"] < 3.0 * e["mujoco_tip"], e
