"""Agreement with MuJoCo on the same arm (issue 25 item 4).

A fulcrum run of `scenes/circle.toml` (rapier, closed loop: the impedance controller drives the
wrist round the paper's circle) records its joint torques step by step. MuJoCo then builds the same
URDF with the same base pose, gravity, joint damping and dry friction, starts from the same state
(the start pose, at rest) and is driven by the same torques, open loop, for 1 s. Its joint angles
and tip path are compared with fulcrum's.

Two cases: the free arm (the body wall switched off: the passive wrist swings as the arm moves) and
the arm in the trocar (the scene's body wall: a 2 kN/m lateral spring-damper at the incision and
the seal's axial friction, applied in MuJoCo as the same forces at the same crossing point).

The tolerance. The two engines integrate differently: rapier's semi-implicit Euler on its
reduced-coordinate multibody, in f32, the trocar spring implicit in its joint; MuJoCo's
`implicitfast` in f64, the trocar force explicit from the state at the start of each substep (as
fulcrum's explicit part is). Both are first order in the step h, so each is off the continuous
motion by O(h), with its own constant. The continuous motion is MuJoCo at h/40 (it halves its
error with each halving of h). The test asks three things of fulcrum: that halving its step halves
its distance from that motion (a different model would leave a floor that does not shrink), that
the distance is within a few times MuJoCo's own at the same h, and that it is small in absolute
terms (numbers in the test).

In the trocar, the wall's deflection itself is compared too: the joints hardly feel a 0.1 mm
deflection, so they alone would pass a MuJoCo wall twice as stiff.

A finding on the way: with MuJoCo's default dry joint friction the passive wrist's roll kept a
floor of 2 mrad against fulcrum's at any h. MuJoCo's friction is a soft constraint (time constant
0.02 s); made hard (its smallest stable time constant, two steps) it moves onto fulcrum's, whose
friction is a bounded impulse, i.e. Coulomb's law: for this arm rapier is the one right about
friction, and the test gives MuJoCo the hard friction. (The friction's whole effect on the roll
over this second is 31 mrad.)

MuJoCo is an optional extra (`pip install "fulcrum[mujoco]"`); `bash tests/python` installs it
and sets FULCRUM_REQUIRE_MUJOCO=1, so there these tests run or fail, never skip.
"""

from __future__ import annotations

import math
import os
import tomllib

import numpy as np
import pytest

import fulcrum
from conftest import SCENES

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
    tau, tip, deflection = [], [], []
    steps = round(seconds / world.dt)
    for _ in range(steps):
        r = world.step()
        tau.append(r.torques)
        q.append(world.joint_positions.copy())
        tip.append(r.true_tip)
        deflection.append(lateral_offset(r.true_wrist, r.true_tip, r.true_fulcrum))
    return {
        "names": world.joint_names,
        "dt": world.dt,
        "q": np.array(q),
        "tau": np.array(tau),
        "tip": np.array(tip),
        "deflection": np.array(deflection),
    }


def lateral_offset(wrist: np.ndarray, tip: np.ndarray, incision: np.ndarray) -> float:
    """How far the shaft's axis passes from the incision, m: the body wall's deflection."""
    u = (tip - wrist) / np.linalg.norm(tip - wrist)
    d = incision - wrist
    return float(np.linalg.norm(d - u * (d @ u)))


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
        # MuJoCo's dry joint friction is a soft constraint (time constant 0.02 s by default):
        # made as hard as it goes (the smallest stable time constant, two steps), it is Coulomb
        # friction, as rapier's (a bounded impulse) is.
        m.dof_solref[:, 0] = 2 * h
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
        assert lateral["kind"] == "linear", "the MuJoCo side models the linear wall only"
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
        q, tip, deflection = [d.qpos[qadr].copy()], [], []
        for tau in run["tau"]:
            for _ in range(substeps):
                d.qfrc_applied[:] = self.wall_force(wall, incision)
                d.qfrc_applied[dofs] += tau
                mujoco.mj_step(self.model, d)
            q.append(d.qpos[qadr].copy())
            tip.append(self.tip())
            deflection.append(lateral_offset(self.shaft()[0], tip[-1], incision))
        return {"q": np.array(q), "tip": np.array(tip), "deflection": np.array(deflection)}


def free_arm() -> fulcrum.Scene:
    """The circle scene with the body wall switched off."""
    scene = fulcrum.Scene.load(SCENES / "circle.toml")
    for path in (
        "body_wall.lateral.stiffness",
        "body_wall.lateral.damping",
        "body_wall.axial_friction.coulomb",
        "body_wall.axial_friction.viscous",
    ):
        scene.set(path, 0.0)
    return scene


def errors(run: dict, mj: dict) -> tuple[float, float]:
    """The largest joint-angle difference (rad) and tip distance (m) over the run."""
    return (
        float(np.max(np.abs(run["q"] - mj["q"]))),
        float(np.max(np.linalg.norm(run["tip"] - mj["tip"], axis=1))),
    )


def against_mujoco(scene: fulcrum.Scene, wall: dict | None, substeps: int) -> dict[str, float]:
    """fulcrum at `substeps` physics substeps against MuJoCo's converged solution (h/40) and
    against MuJoCo at fulcrum's step h, both driven by fulcrum's torques."""
    raw = scene_file("circle")
    scene.set("physics_substeps", substeps)
    run = fulcrum_run(scene, SECONDS)
    h = run["dt"] / substeps
    actuated = raw["robot"]["actuated"]

    def mujoco_at(refine: int) -> dict:
        arm = MujocoArm(raw, h / refine)
        return arm.replay(run, actuated, wall, substeps * refine)

    reference, same_step = mujoco_at(40), mujoco_at(1)
    out = {}
    out["q"], out["tip"] = errors(run, reference)
    out["mujoco_q"], out["mujoco_tip"] = errors(same_step, reference)
    # The wall's deflection (tenths of a millimetre: it moves the joints little), relative to
    # its largest value: what the trocar's spring itself does.
    scale = float(np.max(reference["deflection"]))
    out["deflection"] = float(np.max(np.abs(run["deflection"] - reference["deflection"]))) / scale
    out["mujoco_deflection"] = (
        float(np.max(np.abs(same_step["deflection"] - reference["deflection"]))) / scale
    )
    print(f"substeps {substeps}: " + ", ".join(f"{k} {v:.3g}" for k, v in out.items()))
    return out


@pytest.mark.parametrize("case", ["free arm", "in the trocar"])
def test_fulcrum_and_mujoco_converge_to_the_same_motion_under_the_same_torques(case):
    wall = None if case == "free arm" else scene_file("circle")["body_wall"]
    scene = free_arm() if case == "free arm" else fulcrum.Scene.load(SCENES / "circle.toml")
    one, two = against_mujoco(scene, wall, 1), against_mujoco(scene, wall, 2)
    # First order in h, to MuJoCo's solution: halving the step halves fulcrum's distance from it
    # (a different model — a wrong inertia, a torque on the wrong joint, a missing Coriolis
    # term — would leave a floor that does not shrink). 0.5 expected; 0.65 leaves room for the
    # closed loop's other torques at the second step size.
    assert two["q"] < 0.65 * one["q"], (one, two)
    assert two["tip"] < 0.65 * one["tip"], (one, two)
    # At 1 ms fulcrum's joints are 2.2× (free arm) and 2.9× (trocar) MuJoCo's distance from the
    # converged motion, its tip 0.8× and 1.8×: within 4×.
    assert one["q"] < 4.0 * one["mujoco_q"], one
    assert one["tip"] < 4.0 * one["mujoco_tip"], one
    # And in absolute terms, over 1 s of the circle at 1 ms (measured: tip 0.57 and 0.38 mm,
    # joints 2.5 and 3.4 mrad): the tip within 1 mm, the joints within 5 mrad.
    assert one["tip"] < 1e-3 and one["q"] < 5e-3, one
    if wall is not None:
        # The trocar's spring itself: the wall's deflection (0.1 mm; it moves the joints little,
        # so the joints alone pass a wall twice as stiff in MuJoCo) off the converged one by 8.7 %
        # of its largest value at 1 ms, halving with h. A wall 20 % stiffer in MuJoCo than in
        # fulcrum gives 28 %, twice as stiff 114 %: 15 % bounds it.
        assert one["deflection"] < 0.15, one
        assert two["deflection"] < 0.65 * one["deflection"], (one, two)
