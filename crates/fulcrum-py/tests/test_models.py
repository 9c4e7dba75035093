"""Body walls and hands written in Python, in a whole world; their exceptions come back as
themselves with the step named."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import fulcrum
from conftest import REPO, SCENES

GOLDEN = REPO / "crates" / "fulcrum-sim" / "tests" / "golden" / "free-play-circle.csv"


class FreePlay:
    """The README's FreePlay wall: pushes back only beyond a free play `gap` (m)."""

    def __init__(self, stiffness: float, gap: float) -> None:
        self.stiffness, self.gap = stiffness, gap

    def wrench(self, s, dt):
        d = s.lateral_offset()
        x = float(np.linalg.norm(d))
        if x > self.gap:
            return -d / x * self.stiffness * (x - self.gap)
        return [0.0, 0.0, 0.0]

    def stored_energy(self, s):
        return 0.5 * self.stiffness * max(float(np.linalg.norm(s.lateral_offset())) - self.gap, 0.0) ** 2


def test_the_readme_free_play_wall_in_python_gives_the_rust_run():
    world = fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"), body_wall=FreePlay(2000.0, 0.0001))
    cols = world.run(2.0)
    with open(GOLDEN, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 200
    idx = np.array([int(round(float(r["t"]) / 1e-3)) - 1 for r in rows])
    for ours, theirs in [("true_tip_x", "tip_x"), ("true_tip_y", "tip_y"), ("true_tip_z", "tip_z"),
                         ("wall_deflection", "deflection"), ("wall_force_x", "force_x"),
                         ("wall_force_z", "force_z")]:
        expected = np.array([float(r[theirs]) for r in rows])
        # "To rounding": numpy's norm and nalgebra's may differ in the last bit; the physics is
        # stable, so differences stay near 1e-12 over the 2 s (1e-9 m, 1e-6 N allow 1000x).
        tol = 1e-6 if "force" in ours else 1e-9
        assert np.max(np.abs(cols[ours][idx] - expected)) < tol, ours
    assert np.any(np.abs(cols["wall_force_x"]) > 0.01), "the wall pushed"


class Pusher:
    """A hand that pushes down for 0.2 s, then lets go."""

    def __init__(self) -> None:
        self.seen = []

    def act(self, p):
        self.seen.append(p.t)
        assert p.handle.shape == (3,)
        return None if p.t >= 0.2 else [0.0, 0.0, -2.0]


def test_a_python_hand_drives_the_world_and_can_let_go():
    hand = Pusher()
    world = fulcrum.World(fulcrum.Scene.load(SCENES / "haptic-wall.toml"), hand=hand)
    cols = world.run(1.0)
    # It let go at t = 0.2 s: the run ended on that step (the CLI's "hand let go").
    assert len(cols["t"]) == 201, len(cols["t"])
    assert cols["hand_force_z"][0] == -2.0 and cols["hand_force_z"][-1] == 0.0
    assert cols["hand_phase"][0] == "external"
    assert hand.seen[0] == 0.0


class Broken:
    def __init__(self, at_step: int) -> None:
        self.at, self.n = at_step, 0

    def wrench(self, s, dt):
        self.n += 1
        if self.n == self.at:
            raise KeyError("the model broke")
        return [0.0, 0.0, 0.0]


@pytest.mark.parametrize("how", ["run", "step"])
def test_a_models_exception_comes_back_with_the_step(how):
    # circle.toml has 1 physics substep per step: call n is step n.
    world = fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"), body_wall=Broken(at_step=57))
    with pytest.raises(KeyError) as e:
        if how == "run":
            world.run(1.0)
        else:
            for _ in range(1000):
                world.step()
    notes = " ".join(getattr(e.value, "__notes__", []))
    assert "body_wall.wrench()" in notes and "step 57" in notes, notes


def test_a_hand_returning_garbage_is_an_error_not_a_panic():
    class Bad:
        def act(self, p):
            return "up"

    world = fulcrum.World(fulcrum.Scene.load(SCENES / "haptic-wall.toml"), hand=Bad())
    with pytest.raises(TypeError) as e:
        world.step()
    assert "hand.act()" in " ".join(e.value.__notes__)


def test_objects_without_the_method_are_refused():
    with pytest.raises(TypeError, match="wrench"):
        fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"), body_wall=object())
    with pytest.raises(TypeError, match="act"):
        fulcrum.World(fulcrum.Scene.load(SCENES / "circle.toml"), hand=object())
