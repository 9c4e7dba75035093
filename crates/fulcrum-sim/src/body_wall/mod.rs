//! The body wall: the wrench it exerts on the instrument at the incision.
//!
//! A model sees where the shaft is relative to the incision ([`ShaftState`]) and returns a
//! [`BodyWallWrench`]: a force applied at the point where the shaft crosses the wall, plus a
//! moment. Models compose ([`CompositeBodyWall`]): a lateral model, an optional inclination
//! moment, an optional axial friction. Each model is one file here: its struct is what the
//! scene's TOML deserializes into, and it validates its own parameters. A new lateral model is
//! one file (a struct with `Serialize`/`Deserialize`, `validate()` and [`BodyWall`]) plus one
//! line in the `lateral_models!` list below that names it; a model that can be fitted to a
//! record declares its `FIT` ([`FitSpec`]: parameters, maps, start) in the same file and is marked
//! `fit` on its line, and `fulcrum fit-wall` offers it. A model that needs no scene syntax runs in a
//! full world through [`crate::world::WorldBuilder::body_wall`].
//!
//! Ranges from the literature, for choosing parameters: lateral trocar/abdominal-wall stiffness
//! from about 100 N/m (insufflated abdomen, soft port) up to about 10 kN/m (stiff port in a thick
//! wall); trocar seal friction along the shaft about 0.25–3 N; the wall also resists inclination
//! with moments of the order of 0.1–1 N·m (Javaux et al., IROS 2017, body-wall force sensor).

mod anisotropy;
mod axial_friction;
mod exponential;
mod fitting;
mod hunt_crossley;
mod inclination;
mod linear;
mod quasi_linear_viscoelastic;
pub mod record;
mod standard_linear_solid;
mod table;

pub use anisotropy::{Anisotropic, AnisotropySection};
pub use axial_friction::AxialFriction;
pub use exponential::ExponentialStiffening;
pub use fitting::{FitMap, FitParameter, FitSpec, RecordShape};
pub use hunt_crossley::HuntCrossley;
pub use inclination::{InclinationMoment, InclinationSection};
pub use linear::LinearSpringDamper;
pub use quasi_linear_viscoelastic::{ElasticResponse, QuasiLinearViscoelastic};
pub use standard_linear_solid::StandardLinearSolid;
pub use table::{Curve, ForceTable, MAX_TABLE_ROWS, TableError};

use crate::range::{NonNegative, Positive};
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
    /// `Ok` when `value` is finite and ≥ 0 ([`NonNegative`]'s range).
    pub fn non_negative(field: &'static str, value: f64) -> Result<(), Invalid> {
        Self::check(
            field,
            value,
            NonNegative::contains,
            NonNegative::REQUIREMENT,
        )
    }

    /// `Ok` when `value` is finite and > 0 ([`Positive`]'s range).
    pub fn positive(field: &'static str, value: f64) -> Result<(), Invalid> {
        Self::check(field, value, Positive::contains, Positive::REQUIREMENT)
    }

    fn check(
        field: &'static str,
        value: f64,
        contains: fn(f64) -> bool,
        requirement: &'static str,
    ) -> Result<(), Invalid> {
        if contains(value) {
            Ok(())
        } else {
            Err(Invalid {
                field,
                value,
                requirement,
            })
        }
    }
}

/// The lateral models of a registry: one line per model, `Variant = "kind" (Type)`, followed by
/// `fit` when the model declares how it is fitted (`Type::FIT`, a [`FitSpec`]). From the list the
/// macro makes the enum a scene deserialises (`kind = "…"`), its `build` and `validate`, and
/// `fittable()`, the models `fulcrum fit-wall` offers. The crate's registry is [`LateralModel`];
/// a test builds its own to show that a new model is one file and one line.
#[macro_export]
macro_rules! lateral_models {
    ($(#[$outer:meta])* $vis:vis enum $name:ident {
        $($(#[$doc:meta])* $variant:ident = $kind:literal ($model:ty) $($fit:ident)?,)*
    }) => {
        $(#[$outer])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(tag = "kind")]
        $vis enum $name {
            $($(#[$doc])* #[serde(rename = $kind)] $variant($model),)*
        }

        impl $name {
            /// A fresh (relaxed) model.
            pub fn build(&self) -> Box<dyn $crate::body_wall::BodyWall> {
                match self {
                    $(Self::$variant(m) => Box::new(m.clone()),)*
                }
            }

            /// Checks the model's parameters.
            pub fn validate(&self) -> Result<(), $crate::body_wall::Invalid> {
                match self {
                    $(Self::$variant(m) => m.validate(),)*
                }
            }

            /// The scene's `kind` of this model.
            pub fn kind(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => $kind,)*
                }
            }

            /// Every kind a scene may name, in the list's order.
            pub const KINDS: &'static [&'static str] = &[$($kind),*];

            /// The models that can be fitted, with their kind, in the list's order.
            pub fn fittable() -> Vec<(&'static str, &'static $crate::body_wall::FitSpec<$name>)> {
                #[allow(unused_mut)]
                let mut out = Vec::new();
                $($(
                    let _ = stringify!($fit);
                    out.push(($kind, &<$model>::FIT));
                )?)*
                out
            }
        }
    };
}

lateral_models! {
    /// A lateral body-wall model, as a scene names it.
    pub enum LateralModel {
        /// `F = −k δ − c v` (Kelvin–Voigt).
        Linear = "linear" (LinearSpringDamper) fit,
        /// The same as `linear`: Kelvin–Voigt is a spring and a damper in parallel.
        KelvinVoigt = "kelvin-voigt" (LinearSpringDamper),
        /// `|F| = k δ₀ (e^{|δ|/δ₀} − 1)` plus damping.
        Exponential = "exponential" (ExponentialStiffening) fit,
        /// Standard linear solid.
        StandardLinearSolid = "standard-linear-solid" (StandardLinearSolid) fit,
        /// `F = k δⁿ + λ δⁿ δ̇` (Hunt–Crossley).
        HuntCrossley = "hunt-crossley" (HuntCrossley) fit,
        /// Fung's QLV: an elastic response convolved with a Prony-series relaxation function.
        QuasiLinearViscoelastic = "quasi-linear-viscoelastic" (QuasiLinearViscoelastic) fit,
        /// A measured force–deflection curve (monotone cubic), odd in δ, plus damping.
        Table = "table" (ForceTable),
    }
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
    /// Optional anisotropy of the lateral model: stiffer (or softer) by `ratio` along `axis`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anisotropy: Option<AnisotropySection>,
}

impl BodyWallSection {
    /// Checks every part; the error's field is dotted from `body_wall`
    /// (`body_wall.lateral.stiffness`).
    pub fn validate(&self) -> Result<(), (String, Invalid)> {
        let at =
            |table: &'static str| move |e: Invalid| (format!("body_wall.{table}.{}", e.field), e);
        self.lateral.validate().map_err(at("lateral"))?;
        if let Some(a) = &self.anisotropy {
            a.validate().map_err(at("anisotropy"))?;
        }
        if let Some(i) = &self.inclination {
            i.validate().map_err(at("inclination"))?;
        }
        if let Some(a) = &self.axial_friction {
            a.validate().map_err(at("axial_friction"))?;
        }
        Ok(())
    }

    /// Reads what the section refers to (a table's file, relative to `scene_dir`) and builds
    /// its curves; the scene loader calls it before [`BodyWallSection::validate`].
    pub fn resolve(&mut self, scene_dir: &std::path::Path) -> Result<(), TableError> {
        match &mut self.lateral {
            LateralModel::Table(t) => t.resolve(scene_dir),
            _ => Ok(()),
        }
    }

    /// The model, with the inclination moment's rest direction `rest_dir_world`.
    pub fn build(&self, rest_dir_world: Unit<Vector3<f64>>) -> Box<dyn BodyWall> {
        let lateral = match &self.anisotropy {
            Some(a) => Box::new(a.build(self.lateral.build())),
            None => self.lateral.build(),
        };
        let mut parts: Vec<Box<dyn BodyWall>> = vec![lateral];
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
    /// A direction in the wall plane along which the spring and damper are `ratio` times
    /// stronger (anisotropy; the joint's lateral axes are aligned with it).
    pub stiff_axis: Option<StiffAxis>,
}

/// The stiffer in-plane direction of an anisotropic [`ImplicitLateral`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffAxis {
    /// The direction, world frame (projected ⟂ to the shaft where it is used).
    pub axis_world: Unit<Vector3<f64>>,
    /// Stiffness and damping along it over those across it.
    pub ratio: f64,
}

impl StiffAxis {
    /// The axis projected ⟂ to the shaft direction `dir`, if it has an in-plane part.
    pub fn in_plane(&self, dir: &Unit<Vector3<f64>>) -> Option<Unit<Vector3<f64>>> {
        let a = self.axis_world.into_inner();
        Unit::try_new(a - dir.into_inner() * a.dot(dir), 1e-9)
    }
}

impl ImplicitLateral {
    /// The force this part exerts at the given state: `−K δ − C v⊥`, with `K = k (I + (r − 1)
    /// â âᵀ)` (and `C` alike) for an anisotropic part, `k I` otherwise.
    pub fn force(&self, s: &ShaftState) -> Vector3<f64> {
        let (d, v) = (s.lateral_offset(), s.lateral_velocity());
        let mut f = -d * self.stiffness - v * self.damping;
        if let Some(axis) = &self.stiff_axis
            && let Some(a) = axis.in_plane(&s.dir_world)
        {
            let extra = axis.ratio - 1.0;
            f -= a.into_inner() * (extra * (self.stiffness * d.dot(&a) + self.damping * v.dot(&a)));
        }
        f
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
                    // One lateral model per wall: the first anisotropic part's axis.
                    stiff_axis: acc.stiff_axis.or(i.stiff_axis),
                }
            })
    }
}

/// What the models' tests share.
#[cfg(test)]
pub(crate) mod test_support {
    use super::ShaftState;
    use nalgebra::{Point3, Vector3};

    /// A vertical shaft through a point `offset` beside the incision, moving with `v`.
    pub(crate) fn shaft(offset: Vector3<f64>, v: Vector3<f64>) -> ShaftState {
        ShaftState {
            incision_world: Point3::origin(),
            incision_velocity_world: Vector3::zeros(),
            wrist_world: Point3::from(offset) + Vector3::new(0.0, 0.0, 0.2),
            dir_world: -Vector3::z_axis(),
            crossing_velocity_world: v,
            angular_velocity_world: Vector3::zeros(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::shaft;
    use super::*;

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
    #[test]
    fn hunt_crossley_closed_form_clamp_and_energy() {
        let m = HuntCrossley::new(5e4, 1.5, 1000.0);
        let x: f64 = 0.002;
        // Loading at 0.05 m/s: k δⁿ + λ δⁿ δ̇.
        let s = shaft(Vector3::new(x, 0.0, 0.0), Vector3::new(0.05, 0.0, 0.0));
        let f = m.wrench(&s, 1e-3).force_world;
        let expected = 5e4 * x.powf(1.5) + 1000.0 * x.powf(1.5) * 0.05;
        assert!((f.x + expected).abs() < 1e-12 * expected, "{f:?}");
        assert!(f.y.abs() < 1e-15 && f.z.abs() < 1e-15);
        // Sideways motion does not change the deflection: no damping.
        let side = shaft(Vector3::new(x, 0.0, 0.0), Vector3::new(0.0, 0.3, 0.0));
        assert!((m.wrench(&side, 1e-3).force_world.x + 5e4 * x.powf(1.5)).abs() < 1e-12);
        // Unloading faster than k/λ = 50 m/s: clamped at 0, never pulling.
        let fast = shaft(Vector3::new(x, 0.0, 0.0), Vector3::new(-80.0, 0.0, 0.0));
        assert_eq!(m.wrench(&fast, 1e-3).force_world, Vector3::zeros());
        // dE/dδ = k δⁿ.
        let e = |x: f64| m.stored_energy(&shaft(Vector3::new(x, 0.0, 0.0), Vector3::zeros()));
        let h = 1e-8;
        let de = (e(x + h) - e(x - h)) / (2.0 * h);
        assert!((de - 5e4 * x.powf(1.5)).abs() < 1e-6, "{de}");
        // Continuous at contact: no force at zero deflection, whatever the velocity.
        let zero = shaft(Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0));
        assert_eq!(m.wrench(&zero, 1e-3).force_world, Vector3::zeros());
        // The tangent at the last deflection goes to the solver.
        let mut m = m;
        m.advance(&s, 1e-3);
        let i = m.implicit_lateral(1e-3);
        assert!((i.stiffness - 1.5 * 5e4 * x.sqrt()).abs() < 1e-9);
        assert!((i.damping - 1000.0 * x.powf(1.5)).abs() < 1e-12);
    }

    /// A ramp to δ = R T then held: the QLV closed form of a linear response,
    /// `F = k R [g∞ t + Σ gᵢ τᵢ (1 − e^{−t/τᵢ})]` on the ramp and
    /// `F = k R [g∞ T + Σ gᵢ τᵢ (1 − e^{−T/τᵢ}) e^{−(t−T)/τᵢ}]` held.
    #[test]
    fn quasi_linear_viscoelastic_ramp_and_hold_closed_form() {
        let (k, g_inf) = (3000.0, 0.4);
        let prony = vec![[0.4, 0.05], [0.2, 1.0]];
        let mut m =
            QuasiLinearViscoelastic::new(ElasticResponse::Linear, k, None, g_inf, prony.clone());
        assert_eq!(m.validate(), Ok(()));
        let (rate, ramp_end, dt) = (0.01, 0.2, 1e-3);
        let closed = |t: f64| {
            let on_ramp = t <= ramp_end + 1e-12;
            let tr = t.min(ramp_end);
            let terms: f64 = prony
                .iter()
                .map(|[g, tau]| {
                    let built = g * tau * (1.0 - (-tr / tau).exp());
                    if on_ramp {
                        built
                    } else {
                        built * (-(t - ramp_end) / tau).exp()
                    }
                })
                .sum();
            k * rate * (g_inf * tr + terms)
        };
        let mut worst: f64 = 0.0;
        for step in 1..=2000 {
            let t = step as f64 * dt;
            let x = rate * t.min(ramp_end);
            let v = if t <= ramp_end + 1e-12 { rate } else { 0.0 };
            let s = shaft(Vector3::new(x, 0.0, 0.0), Vector3::new(v, 0.0, 0.0));
            m.advance(&s, dt);
            // The force now (no step ahead).
            let f = -m.wrench(&s, 0.0).force_world.x;
            worst = worst.max((f - closed(t)).abs() / closed(t));
        }
        // The recursion is exact for a response linear in time over each step: rounding only.
        assert!(worst < 1e-9, "relative error {worst}");
        // Held long: relaxed to g∞ k δ (within e^{-1.8/1.0} of the slow term).
        let held = -m
            .wrench(
                &shaft(Vector3::new(rate * ramp_end, 0.0, 0.0), Vector3::zeros()),
                0.0,
            )
            .force_world
            .x;
        assert!(held > g_inf * k * rate * ramp_end && held < 0.5 * k * rate * ramp_end);
        // Linear response: the stored energy is the generalised Maxwell model's.
        let e = m.stored_energy(&shaft(
            Vector3::new(rate * ramp_end, 0.0, 0.0),
            Vector3::zeros(),
        ));
        assert!(e > 0.5 * g_inf * k * (rate * ramp_end).powi(2));
    }

    #[test]
    fn quasi_linear_viscoelastic_parameters_are_checked() {
        let ok = QuasiLinearViscoelastic::new(
            ElasticResponse::Exponential,
            1500.0,
            Some(0.01),
            0.4,
            vec![[0.6, 0.1]],
        );
        assert_eq!(ok.validate(), Ok(()));
        let field = |m: QuasiLinearViscoelastic| m.validate().map_err(|e| e.field);
        let mut m = ok.clone();
        m.g_infinity = 0.5;
        assert_eq!(field(m), Err("g_infinity"));
        let mut m = ok.clone();
        m.length = None;
        assert_eq!(field(m), Err("length"));
        let mut m = ok.clone();
        m.elastic = ElasticResponse::Linear;
        assert_eq!(field(m), Err("length"));
        let mut m = ok.clone();
        m.prony = vec![[0.6, 0.0]];
        assert_eq!(field(m), Err("prony"));
        let mut m = ok.clone();
        m.prony = vec![[0.6 / 9.0, 0.1]; 9];
        assert_eq!(field(m), Err("prony"));
        // The exponential response at small deflection is the linear one, up to the series'
        // next term k δ²/(2 δ₀).
        let f = ok.elastic_magnitude(1e-6);
        assert!((f - 1500.0 * 1e-6).abs() < 1.01 * 1500.0 * 1e-12 / 0.02);
    }

    #[test]
    fn anisotropy_scales_the_stiffness_along_its_axis_only() {
        let linear = LinearSpringDamper {
            stiffness: 2000.0,
            damping: 0.0,
        };
        let a = AnisotropySection {
            axis: [0.0, 2.0, 0.0],
            ratio: 3.0,
        };
        assert_eq!(a.validate(), Ok(()));
        let m = a.build(Box::new(linear));
        let d = Vector3::new(0.001, 0.002, 0.0);
        let s = shaft(d, Vector3::zeros());
        let f = m.wrench(&s, 1e-3).force_world;
        // k (I + (r − 1) â âᵀ) δ: r k along y, k along x.
        assert!((f - Vector3::new(-2.0, -12.0, 0.0)).norm() < 1e-12, "{f:?}");
        let e = m.stored_energy(&s);
        assert!((e - 0.5 * 2000.0 * (0.001f64.powi(2) + 3.0 * 0.002f64.powi(2))).abs() < 1e-15);
        // The implicit spring is the inner one with the same anisotropy: all of it implicit.
        let i = m.implicit_lateral(1e-3);
        assert_eq!(
            (i.stiffness, i.stiff_axis.map(|a| a.ratio)),
            (2000.0, Some(3.0))
        );
        assert!((i.force(&s) - f).norm() < 1e-12);
        // An axis along the shaft has no in-plane part: isotropic.
        let along = AnisotropySection {
            axis: [0.0, 0.0, 1.0],
            ratio: 3.0,
        }
        .build(Box::new(linear));
        assert!((along.wrench(&s, 1e-3).force_world + d * 2000.0).norm() < 1e-12);
        assert_eq!(
            AnisotropySection {
                axis: [0.0; 3],
                ratio: 2.0
            }
            .validate()
            .map_err(|e| e.field),
            Err("axis")
        );
        assert_eq!(
            AnisotropySection {
                axis: [1.0, 0.0, 0.0],
                ratio: 1e3
            }
            .validate()
            .map_err(|e| e.field),
            Err("ratio")
        );
        assert_eq!(
            AnisotropySection {
                axis: [1.0, 0.0, 0.0],
                ratio: 0.5
            }
            .validate(),
            Ok(())
        );
    }
}
