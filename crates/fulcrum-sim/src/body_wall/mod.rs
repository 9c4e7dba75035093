//! The body wall: the wrench it exerts on the instrument at the incision.
//!
//! A model sees where the shaft is relative to the incision ([`ShaftState`]) and returns a
//! [`BodyWallWrench`]: a force applied at the point where the shaft crosses the wall, plus a
//! moment. Models compose ([`CompositeBodyWall`]): a lateral model, an optional inclination
//! moment, an optional axial friction. Each model is one file here: its struct is what the
//! scene's TOML deserializes into, and it validates its own parameters. A new lateral model is
//! one file (a struct with `Serialize`/`Deserialize`, `validate()` and [`BodyWall`]) plus one
//! line in the `lateral_models!` list below that names it. A model that needs no scene syntax runs in a
//! full world through [`crate::world::WorldBuilder::body_wall`].
//!
//! Ranges from the literature, for choosing parameters: lateral trocar/abdominal-wall stiffness
//! from about 100 N/m (insufflated abdomen, soft port) up to about 10 kN/m (stiff port in a thick
//! wall); trocar seal friction along the shaft about 0.25–3 N; the wall also resists inclination
//! with moments of the order of 0.1–1 N·m (Javaux et al., IROS 2017, body-wall force sensor).

mod axial_friction;
mod exponential;
mod inclination;
mod linear;
mod standard_linear_solid;

pub use axial_friction::AxialFriction;
pub use exponential::ExponentialStiffening;
pub use inclination::{InclinationMoment, InclinationSection};
pub use linear::LinearSpringDamper;
pub use standard_linear_solid::StandardLinearSolid;

use nalgebra::{Point3, Unit, Vector3};
use serde::{Deserialize, Serialize};

/// A model parameter out of range: the field (relative to the model's table), its value and
/// what it must be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Invalid {
    /// The field, as written in the model's table.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must be.
    pub requirement: &'static str,
}

impl Invalid {
    /// `Ok` when `value` is finite and ≥ 0.
    pub fn non_negative(field: &'static str, value: f64) -> Result<(), Invalid> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(Invalid {
                field,
                value,
                requirement: "finite and ≥ 0",
            })
        }
    }

    /// `Ok` when `value` is finite and > 0.
    pub fn positive(field: &'static str, value: f64) -> Result<(), Invalid> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(Invalid {
                field,
                value,
                requirement: "finite and > 0",
            })
        }
    }
}

/// The lateral models a scene can name (`[body_wall] lateral = { kind = "…", … }`): one line
/// per model, `Variant(Type)`; the kind is the variant's name in kebab case.
macro_rules! lateral_models {
    ($($(#[$doc:meta])* $variant:ident($model:ty),)*) => {
        /// A lateral body-wall model, as a scene names it.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind", rename_all = "kebab-case")]
        pub enum LateralModel {
            $($(#[$doc])* $variant($model),)*
        }

        impl LateralModel {
            /// A fresh (relaxed) model.
            pub fn build(&self) -> Box<dyn BodyWall> {
                match self {
                    $(Self::$variant(m) => Box::new(m.clone()),)*
                }
            }

            /// Checks the model's parameters.
            pub fn validate(&self) -> Result<(), Invalid> {
                match self {
                    $(Self::$variant(m) => m.validate(),)*
                }
            }
        }
    };
}

lateral_models! {
    /// `F = −k δ − c v` (Kelvin–Voigt).
    Linear(LinearSpringDamper),
    /// The same as `linear`: Kelvin–Voigt is a spring and a damper in parallel.
    KelvinVoigt(LinearSpringDamper),
    /// `|F| = k δ₀ (e^{|δ|/δ₀} − 1)` plus damping.
    Exponential(ExponentialStiffening),
    /// Standard linear solid.
    StandardLinearSolid(StandardLinearSolid),
}

/// `[body_wall]`: a lateral model, an optional inclination moment, an optional seal friction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyWallSection {
    /// Lateral model.
    pub lateral: LateralModel,
    /// Optional moment resisting inclination away from the start direction.
    #[serde(default)]
    pub inclination: Option<InclinationSection>,
    /// Optional seal friction along the shaft.
    #[serde(default)]
    pub axial_friction: Option<AxialFriction>,
}

impl BodyWallSection {
    /// Checks every part; the error's field is dotted from `body_wall`
    /// (`body_wall.lateral.stiffness`).
    pub fn validate(&self) -> Result<(), (String, Invalid)> {
        let at =
            |table: &'static str| move |e: Invalid| (format!("body_wall.{table}.{}", e.field), e);
        self.lateral.validate().map_err(at("lateral"))?;
        if let Some(i) = &self.inclination {
            i.validate().map_err(at("inclination"))?;
        }
        if let Some(a) = &self.axial_friction {
            a.validate().map_err(at("axial_friction"))?;
        }
        Ok(())
    }

    /// The model, with the inclination moment's rest direction `rest_dir_world`.
    pub fn build(&self, rest_dir_world: Unit<Vector3<f64>>) -> Box<dyn BodyWall> {
        let mut parts: Vec<Box<dyn BodyWall>> = vec![self.lateral.build()];
        if let Some(i) = &self.inclination {
            parts.push(Box::new(i.build(rest_dir_world)));
        }
        if let Some(a) = &self.axial_friction {
            parts.push(Box::new(*a));
        }
        Box::new(CompositeBodyWall::new(parts))
    }
}

/// The shaft relative to the incision, all in the world frame, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaftState {
    /// The incision point (where the wall is).
    pub incision_world: Point3<f64>,
    /// Its velocity.
    pub incision_velocity_world: Vector3<f64>,
    /// A point on the instrument axis (the wrist).
    pub wrist_world: Point3<f64>,
    /// Unit direction of the axis, wrist towards tip.
    pub dir_world: Unit<Vector3<f64>>,
    /// Velocity of the instrument's material point now at the crossing point.
    pub crossing_velocity_world: Vector3<f64>,
    /// Angular velocity of the instrument.
    pub angular_velocity_world: Vector3<f64>,
}

impl ShaftState {
    /// Distance from the wrist to the crossing point along the axis, m.
    pub fn depth(&self) -> f64 {
        (self.incision_world - self.wrist_world).dot(&self.dir_world)
    }

    /// Where the axis crosses the wall: the point of the axis closest to the incision.
    pub fn crossing_world(&self) -> Point3<f64> {
        self.wrist_world + self.dir_world.into_inner() * self.depth()
    }

    /// Crossing point minus incision: the lateral deflection of the wall, ⟂ to the axis, m.
    pub fn lateral_offset(&self) -> Vector3<f64> {
        self.crossing_world() - self.incision_world
    }

    fn relative_velocity(&self) -> Vector3<f64> {
        self.crossing_velocity_world - self.incision_velocity_world
    }

    /// Lateral velocity of the shaft relative to the wall, ⟂ to the axis, m/s.
    pub fn lateral_velocity(&self) -> Vector3<f64> {
        let v = self.relative_velocity();
        v - self.dir_world.into_inner() * v.dot(&self.dir_world)
    }

    /// Sliding velocity along the axis (positive: inserting deeper), m/s.
    pub fn axial_velocity(&self) -> f64 {
        self.relative_velocity().dot(&self.dir_world)
    }
}

/// What the wall exerts on the instrument: `force_world` at the crossing point, plus a pure moment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyWallWrench {
    /// Force on the instrument, N, applied at [`ShaftState::crossing_world`].
    pub force_world: Vector3<f64>,
    /// Moment on the instrument, N·m.
    pub torque_world: Vector3<f64>,
}

impl std::ops::Add for BodyWallWrench {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            force_world: self.force_world + o.force_world,
            torque_world: self.torque_world + o.torque_world,
        }
    }
}

/// A linear lateral spring-damper that the simulation integrates implicitly (a soft joint in
/// rapier's solver). A model declares the part of itself that is one; the world applies the rest
/// of [`BodyWall::wrench`] explicitly.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImplicitLateral {
    /// N/m.
    pub stiffness: f64,
    /// N·s/m.
    pub damping: f64,
}

impl ImplicitLateral {
    /// The force this part exerts at the given state: `−k δ − c v⊥`.
    pub fn force(&self, s: &ShaftState) -> Vector3<f64> {
        -s.lateral_offset() * self.stiffness - s.lateral_velocity() * self.damping
    }
}

/// A body-wall model.
pub trait BodyWall: Send {
    /// The wrench over the coming step of `dt` s, at the shaft state at its start. Does not
    /// change the model: internal state moves on in [`BodyWall::advance`].
    fn wrench(&self, shaft: &ShaftState, dt: f64) -> BodyWallWrench;

    /// Moves internal state (if any) over a step of `dt` s that ended at `shaft` (default:
    /// nothing). Called after the physics step, with the velocity the step produced: a model
    /// that updated its state from the velocity at the step's start lagged the implicit solver by
    /// one step and, for the standard linear solid, threw the arm 0.5 m about.
    fn advance(&mut self, _shaft: &ShaftState, _dt: f64) {}

    /// Elastic energy stored in the wall, J (for energy checks; 0 for purely dissipative parts).
    fn stored_energy(&self, shaft: &ShaftState) -> f64;

    /// Forgets internal state.
    fn reset(&mut self) {}

    /// The part of [`BodyWall::wrench`] over the coming step of `dt` s that is a linear lateral
    /// spring-damper, for implicit integration (default: none, all explicit). Stiff parts belong here: explicitly, a 10 kN/m
    /// wall pumps energy into the arm.
    fn implicit_lateral(&self, _dt: f64) -> ImplicitLateral {
        ImplicitLateral::default()
    }
}

/// Several models acting together; their wrenches add.
pub struct CompositeBodyWall {
    parts: Vec<Box<dyn BodyWall>>,
}

impl CompositeBodyWall {
    /// The sum of `parts`.
    pub fn new(parts: Vec<Box<dyn BodyWall>>) -> Self {
        Self { parts }
    }
}

impl BodyWall for CompositeBodyWall {
    fn advance(&mut self, s: &ShaftState, dt: f64) {
        self.parts.iter_mut().for_each(|p| p.advance(s, dt));
    }
    fn wrench(&self, s: &ShaftState, dt: f64) -> BodyWallWrench {
        self.parts
            .iter()
            .fold(BodyWallWrench::default(), |acc, p| acc + p.wrench(s, dt))
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        self.parts.iter().map(|p| p.stored_energy(s)).sum()
    }
    fn reset(&mut self) {
        self.parts.iter_mut().for_each(|p| p.reset());
    }
    fn implicit_lateral(&self, dt: f64) -> ImplicitLateral {
        self.parts
            .iter()
            .fold(ImplicitLateral::default(), |acc, p| {
                let i = p.implicit_lateral(dt);
                ImplicitLateral {
                    stiffness: acc.stiffness + i.stiffness,
                    damping: acc.damping + i.damping,
                }
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vertical shaft through a point `offset` beside the incision, moving with `v`.
    fn shaft(offset: Vector3<f64>, v: Vector3<f64>) -> ShaftState {
        ShaftState {
            incision_world: Point3::origin(),
            incision_velocity_world: Vector3::zeros(),
            wrist_world: Point3::from(offset) + Vector3::new(0.0, 0.0, 0.2),
            dir_world: -Vector3::z_axis(),
            crossing_velocity_world: v,
            angular_velocity_world: Vector3::zeros(),
        }
    }

    #[test]
    fn geometry_of_the_crossing() {
        let s = shaft(
            Vector3::new(0.003, -0.004, 0.0),
            Vector3::new(0.1, 0.0, -0.2),
        );
        assert!((s.depth() - 0.2).abs() < 1e-15);
        assert!((s.lateral_offset() - Vector3::new(0.003, -0.004, 0.0)).norm() < 1e-15);
        assert!((s.lateral_velocity() - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-15);
        assert!((s.axial_velocity() - 0.2).abs() < 1e-15);
    }

    #[test]
    fn linear_spring_damper_closed_form() {
        let m = LinearSpringDamper {
            stiffness: 2000.0,
            damping: 5.0,
        };
        let s = shaft(Vector3::new(0.002, 0.0, 0.0), Vector3::new(0.0, 0.1, 0.0));
        let w = m.wrench(&s, 1e-3);
        assert!((w.force_world - Vector3::new(-4.0, -0.5, 0.0)).norm() < 1e-12);
        assert!((m.stored_energy(&s) - 0.5 * 2000.0 * 0.002f64.powi(2)).abs() < 1e-15);
    }

    #[test]
    fn exponential_stiffening_closed_form_and_energy_is_its_integral() {
        let m = ExponentialStiffening {
            stiffness: 1000.0,
            length: 0.01,
            damping: 0.0,
        };
        let x = 0.02;
        let s = shaft(Vector3::new(x, 0.0, 0.0), Vector3::zeros());
        let f = m.wrench(&s, 1e-3).force_world.x;
        assert!((f + 1000.0 * 0.01 * (2f64.exp() - 1.0)).abs() < 1e-9);
        // dE/dx = |F|.
        let h = 1e-7;
        let e = |x: f64| m.stored_energy(&shaft(Vector3::new(x, 0.0, 0.0), Vector3::zeros()));
        assert!(((e(x + h) - e(x - h)) / (2.0 * h) + f).abs() < 1e-5);
        // Small deflections: the linear stiffness, up to the series' next term k x²/(2δ₀).
        let small = shaft(Vector3::new(1e-6, 0.0, 0.0), Vector3::zeros());
        let f_small = m.wrench(&small, 1e-3).force_world.x;
        let next_term = 1000.0 * 1e-12 / (2.0 * 0.01);
        assert!(
            (f_small + 1000.0 * 1e-6).abs() < 1.01 * next_term,
            "{f_small}"
        );
    }

    #[test]
    fn standard_linear_solid_relaxes_from_instantaneous_to_equilibrium_stiffness() {
        let (k_inf, k1, tau) = (500.0, 1500.0, 0.2);
        let mut m = StandardLinearSolid::new(k_inf, k1, tau);
        // A ramp to 1 mm in 1 ms (fast against τ), then held.
        let dt = 1e-4;
        let x_final = 0.001;
        let mut t = 0.0;
        let mut f = 0.0;
        while t < 1e-3 - 1e-12 {
            t += dt;
            let s = shaft(
                Vector3::new(x_final * t / 1e-3, 0.0, 0.0),
                Vector3::new(x_final / 1e-3, 0.0, 0.0),
            );
            f = m.wrench(&s, dt).force_world.x;
            m.advance(&s, dt);
        }
        // Just after the ramp: ≈ (k∞ + k₁) x, less the relaxation during the 1 ms ramp
        // (≈ 0.25 %, τ = 200 ms).
        assert!(
            (f + (k_inf + k1) * x_final).abs() < 0.005 * (k_inf + k1) * x_final,
            "{f}"
        );
        let held = shaft(Vector3::new(x_final, 0.0, 0.0), Vector3::zeros());
        let f_tau = m.wrench(&held, tau).force_world.x;
        m.advance(&held, tau);
        // After one τ held: k∞ x + k₁ x e^{-1} (to the same 0.25 %).
        let expected = k_inf * x_final + k1 * x_final * (-1f64).exp();
        assert!(
            (f_tau + expected).abs() < 0.005 * expected,
            "{f_tau} vs {expected}"
        );
        let f_inf = m.wrench(&held, 20.0 * tau).force_world.x;
        m.advance(&held, 20.0 * tau);
        assert!((f_inf + k_inf * x_final).abs() < 1e-6);
    }

    #[test]
    fn inclination_moment_turns_the_axis_back_to_rest() {
        let rest = -Vector3::z_axis();
        let m = InclinationMoment {
            stiffness: 0.5,
            damping: 0.0,
            rest_dir_world: rest,
        };
        let theta = 0.2f64;
        let mut s = shaft(Vector3::zeros(), Vector3::zeros());
        s.dir_world = Unit::new_normalize(Vector3::new(theta.sin(), 0.0, -theta.cos()));
        let tau = m.wrench(&s, 1e-3).torque_world;
        // The axis leans towards +x; turning it back is a rotation about −y... i × r direction.
        let expected = s.dir_world.cross(&rest).normalize() * (0.5 * theta);
        assert!((tau - expected).norm() < 1e-12, "{tau:?}");
        // Applying it for a small rotation reduces θ.
        let turned = nalgebra::UnitQuaternion::from_scaled_axis(tau * 1e-3) * s.dir_world;
        assert!(turned.angle(&rest) < theta);
        assert!((m.stored_energy(&s) - 0.5 * 0.5 * theta * theta).abs() < 1e-12);
    }

    #[test]
    fn axial_friction_opposes_sliding() {
        let sharp = AxialFriction {
            coulomb: 1.0,
            viscous: 2.0,
            stick_velocity: 0.0,
        };
        let s = shaft(Vector3::zeros(), Vector3::new(0.0, 0.0, -0.05));
        // Moving deeper (along −z = the axis) at 5 cm/s: F = −(1 + 2·0.05) along the axis.
        let f = sharp.wrench(&s, 1e-3).force_world;
        assert!((f - Vector3::new(0.0, 0.0, 1.1)).norm() < 1e-12);
        let smooth = AxialFriction {
            stick_velocity: 0.01,
            ..sharp
        };
        let f = smooth.wrench(&s, 1e-3).force_world.z;
        assert!((f - (5f64.tanh() + 0.1)).abs() < 1e-12);
        let still = shaft(Vector3::zeros(), Vector3::zeros());
        assert_eq!(sharp.wrench(&still, 1e-3).force_world, Vector3::zeros());
    }

    #[test]
    fn composite_adds_its_parts() {
        let c = CompositeBodyWall::new(vec![
            Box::new(LinearSpringDamper {
                stiffness: 1000.0,
                damping: 0.0,
            }),
            Box::new(AxialFriction {
                coulomb: 0.5,
                viscous: 0.0,
                stick_velocity: 0.0,
            }),
        ]);
        let s = shaft(Vector3::new(0.001, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.1));
        let f = c.wrench(&s, 1e-3).force_world;
        assert!((f - Vector3::new(-1.0, 0.0, -0.5)).norm() < 1e-12);
    }
}
