//! The README's "adding a model" example, compiled and checked: a wall with free play.

use fulcrum_sim::body_wall::{BodyWall, BodyWallWrench, ShaftState};
use nalgebra::{Point3, Vector3};

/// A wall that only pushes back beyond a free play `gap` (m).
pub struct FreePlay {
    /// N/m beyond the gap.
    pub stiffness: f64,
    /// Free play, m.
    pub gap: f64,
}

impl BodyWall for FreePlay {
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let d = s.lateral_offset();
        let x = d.norm();
        let f = if x > self.gap {
            -d / x * self.stiffness * (x - self.gap)
        } else {
            Vector3::zeros()
        };
        BodyWallWrench {
            force_world: f,
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        0.5 * self.stiffness * (s.lateral_offset().norm() - self.gap).max(0.0).powi(2)
    }
}

#[test]
fn free_play_pushes_only_beyond_the_gap() {
    let wall = FreePlay {
        stiffness: 1000.0,
        gap: 0.001,
    };
    let at = |x: f64| ShaftState {
        incision_world: Point3::origin(),
        incision_velocity_world: Vector3::zeros(),
        wrist_world: Point3::new(x, 0.0, 0.2),
        dir_world: -Vector3::z_axis(),
        crossing_velocity_world: Vector3::zeros(),
        angular_velocity_world: Vector3::zeros(),
    };
    assert_eq!(wall.wrench(&at(0.0005), 1e-3).force_world, Vector3::zeros());
    let f = wall.wrench(&at(0.003), 1e-3).force_world;
    assert!((f - Vector3::new(-2.0, 0.0, 0.0)).norm() < 1e-12);
    assert!((wall.stored_energy(&at(0.003)) - 0.5 * 1000.0 * 0.002f64.powi(2)).abs() < 1e-15);
}
