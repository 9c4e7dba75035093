//! A new lateral body-wall model is one file and one line: this test is that file. It declares a
//! cubic spring (parameters, closed form, implicit part, stored energy, how it is fitted) and
//! registers it with one line of `lateral_models!`, the macro that makes the crate's own
//! `LateralModel`. The registry then deserialises it from a scene's `kind`, validates it with
//! the field's name, builds it, and offers it for fitting, with nothing else written.

use fulcrum_sim::body_wall::{
    BodyWall, BodyWallWrench, FitMap, FitParameter, FitSpec, ImplicitLateral, Invalid,
    LinearSpringDamper, RecordShape, ShaftState,
};
use fulcrum_sim::lateral_models;
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// `F = −k δ − k₃ |δ|² δ`: a spring stiffening with the cube of the deflection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CubicSpring {
    /// Linear stiffness k, N/m.
    pub stiffness: f64,
    /// Cubic stiffness k₃, N/m³.
    pub cubic: f64,
}

impl CubicSpring {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Invalid> {
        Invalid::non_negative("stiffness", self.stiffness)?;
        Invalid::non_negative("cubic", self.cubic)
    }

    /// How it is fitted: both stiffnesses positive (logs), from the secant stiffness and a cubic
    /// term that doubles the force at the largest deflection.
    pub const FIT: FitSpec<Models> = FitSpec {
        parameters: &[
            FitParameter::log("stiffness", "N/m"),
            FitParameter::log("cubic", "N/m³"),
        ],
        start: |r| {
            vec![
                r.secant_stiffness.ln(),
                (r.secant_stiffness / (r.max_deflection * r.max_deflection)).ln(),
            ]
        },
        model: |p| {
            Models::Cubic(CubicSpring {
                stiffness: p[0],
                cubic: p[1],
            })
        },
    };
}

impl BodyWall for CubicSpring {
    fn implicit_lateral(&self, _dt: f64) -> ImplicitLateral {
        // The linear part is implicit (stable however stiff); the cubic part explicit.
        ImplicitLateral {
            stiffness: self.stiffness,
            damping: 0.0,
            stiff_axis: None,
        }
    }
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let d = s.lateral_offset();
        BodyWallWrench {
            force_world: -d * (self.stiffness + self.cubic * d.norm_squared()),
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        let d2 = s.lateral_offset().norm_squared();
        0.5 * self.stiffness * d2 + 0.25 * self.cubic * d2 * d2
    }
}

// The one line, beside one of the crate's own models (a model's `FIT` makes its registry's
// enum, so the crate's linear wall joins this registry unfitted).
lateral_models! {
    /// A registry of two models.
    pub enum Models {
        /// The crate's linear wall.
        Linear = "linear" (LinearSpringDamper),
        /// The model of this file.
        Cubic = "test-cubic" (CubicSpring) fit,
    }
}

#[derive(Deserialize)]
struct Section {
    lateral: Models,
}

fn shaft_at(offset_x: f64) -> ShaftState {
    ShaftState {
        incision_world: Point3::origin(),
        incision_velocity_world: Vector3::zeros(),
        wrist_world: Point3::new(offset_x, 0.0, 0.25),
        dir_world: -Vector3::z_axis(),
        crossing_velocity_world: Vector3::zeros(),
        angular_velocity_world: Vector3::zeros(),
    }
}

#[test]
fn the_one_file_model_is_read_checked_built_and_offered_for_fitting() {
    // Read from a scene's table by its kind.
    let s: Section =
        toml::from_str("lateral = { kind = \"test-cubic\", stiffness = 1000.0, cubic = 4e6 }")
            .expect("parses");
    assert_eq!(s.lateral.kind(), "test-cubic");
    assert_eq!(Models::KINDS, ["linear", "test-cubic"]);
    s.lateral.validate().expect("valid");
    // Checked with the field's name.
    let bad: Section =
        toml::from_str("lateral = { kind = \"test-cubic\", stiffness = 1000.0, cubic = -1.0 }")
            .expect("parses");
    let e = bad.lateral.validate().expect_err("negative cubic");
    assert_eq!((e.field, e.value), ("cubic", -1.0));
    // An unknown field is refused, as for every model.
    assert!(
        toml::from_str::<Section>(
            "lateral = { kind = \"test-cubic\", stiffness = 1.0, cubic = 1.0, k4 = 1.0 }"
        )
        .is_err()
    );
    // Built, it gives its closed form: at δ = 10 mm, F = −(1000 · 0.01 + 4e6 · 1e-6) = −14 N.
    let wall = s.lateral.build();
    let shaft = shaft_at(0.01);
    assert!((shaft.lateral_offset().x - 0.01).abs() < 1e-15);
    let f = wall.wrench(&shaft, 1e-3).force_world;
    assert!(
        (f.x + 14.0).abs() < 1e-9 && f.y == 0.0 && f.z.abs() < 1e-12,
        "{f}"
    );
    // Energy: ½ k δ² + ¼ k₃ δ⁴ = 0.05 + 0.01 J; the implicit part is the linear spring.
    assert!((wall.stored_energy(&shaft) - 0.06).abs() < 1e-12);
    assert_eq!(wall.implicit_lateral(1e-3).stiffness, 1000.0);
    // Offered for fitting (the unmarked model is not), with its parameters, start and model.
    let fittable = Models::fittable();
    let kinds: Vec<&str> = fittable.iter().map(|(k, _)| *k).collect();
    assert_eq!(kinds, ["test-cubic"]);
    let spec = fittable[0].1;
    let names: Vec<&str> = spec.parameters.iter().map(|p| p.name).collect();
    assert_eq!(names, ["stiffness", "cubic"]);
    let shape = RecordShape {
        secant_stiffness: 1000.0,
        max_deflection: 0.01,
        span: 2.0,
    };
    let (p, dp) = spec.natural(&(spec.start)(&shape));
    assert!(
        (p[0] - 1000.0).abs() < 1e-9 && (p[1] - 1e7).abs() < 1e-3,
        "{p:?}"
    );
    assert_eq!(p, dp, "logs: the derivative of e^u is e^u");
    assert_eq!(
        (spec.model)(&[1000.0, 4e6]),
        Models::Cubic(CubicSpring {
            stiffness: 1000.0,
            cubic: 4e6
        })
    );
}

#[test]
fn the_fit_maps_keep_parameters_in_their_ranges() {
    for u in [-50.0, -3.0, 0.0, 2.5, 40.0] {
        let (v, d) = FitMap::Logistic { lo: 1.0, hi: 4.0 }.natural(u);
        assert!((1.0..=4.0).contains(&v) && d >= 0.0, "{u}: {v} {d}");
        let (v, d) = FitMap::Log.natural(u);
        assert!(v > 0.0 && v == d);
        assert_eq!(FitMap::Free.natural(u), (u, 1.0));
    }
    // The midpoint of a logistic map at u = 0, with slope (hi − lo) / 4.
    assert_eq!(
        FitMap::Logistic { lo: 1.0, hi: 4.0 }.natural(0.0),
        (2.5, 0.75)
    );
}
