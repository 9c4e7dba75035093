//! The body wall: the wrench it exerts on the instrument at the incision.
//!
//! A model sees where the shaft is relative to the incision ([`ShaftState`]) and returns a
//! [`BodyWallWrench`]: a force applied at the point where the shaft crosses the wall, plus a
//! moment. Models compose ([`CompositeBodyWall`]): a lateral model, an optional inclination
//! moment, an optional axial friction. A new model is one struct implementing [`BodyWall`] plus
//! one variant in the scene schema.
//!
//! Ranges from the literature, for choosing parameters: lateral trocar/abdominal-wall stiffness
//! from about 100 N/m (insufflated abdomen, soft port) up to about 10 kN/m (stiff port in a thick
//! wall); trocar seal friction along the shaft about 0.25–3 N; the wall also resists inclination
//! with moments of the order of 0.1–1 N·m (Javaux et al., IROS 2017, body-wall force sensor).

use nalgebra::{Point3, Unit, Vector3};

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

/// Linear lateral spring-damper (Kelvin–Voigt): `F = −k δ − c v⊥` (default model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSpringDamper {
    /// Lateral stiffness k, N/m.
    pub stiffness: f64,
    /// Lateral damping c, N·s/m.
    pub damping: f64,
}

impl BodyWall for LinearSpringDamper {
    fn implicit_lateral(&self, _dt: f64) -> ImplicitLateral {
        ImplicitLateral {
            stiffness: self.stiffness,
            damping: self.damping,
        }
    }
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        BodyWallWrench {
            force_world: -s.lateral_offset() * self.stiffness - s.lateral_velocity() * self.damping,
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        0.5 * self.stiffness * s.lateral_offset().norm_squared()
    }
}

/// Exponentially stiffening lateral spring with linear damping:
/// `|F| = k δ₀ (e^{|δ|/δ₀} − 1)` against the deflection (≈ `k |δ|` for `|δ| ≪ δ₀`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExponentialStiffening {
    /// Stiffness at zero deflection k, N/m.
    pub stiffness: f64,
    /// Deflection over which the stiffness grows by e, m.
    pub length: f64,
    /// Lateral damping, N·s/m.
    pub damping: f64,
}

impl BodyWall for ExponentialStiffening {
    /// The small-deflection stiffness and the damping are implicit; the stiffening is explicit.
    fn implicit_lateral(&self, _dt: f64) -> ImplicitLateral {
        ImplicitLateral {
            stiffness: self.stiffness,
            damping: self.damping,
        }
    }
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let d = s.lateral_offset();
        let x = d.norm();
        let elastic = if x > 0.0 {
            -d / x * (self.stiffness * self.length * (x / self.length).exp_m1())
        } else {
            Vector3::zeros()
        };
        BodyWallWrench {
            force_world: elastic - s.lateral_velocity() * self.damping,
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        let x = s.lateral_offset().norm();
        self.stiffness * self.length * (self.length * (x / self.length).exp_m1() - x)
    }
}

/// Standard linear solid (Zener): a spring `k∞` in parallel with a Maxwell arm (spring `k₁` in
/// series with a damper, relaxation time τ). Its force relaxes from `(k∞ + k₁) δ` to `k∞ δ`
/// after a step. The Maxwell arm's force is integrated exactly for a velocity constant over `dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandardLinearSolid {
    /// Equilibrium stiffness k∞, N/m.
    pub stiffness_equilibrium: f64,
    /// Maxwell arm stiffness k₁, N/m.
    pub stiffness_maxwell: f64,
    /// Relaxation time τ = c₁/k₁, s.
    pub relaxation_time: f64,
    maxwell_force: Vector3<f64>,
}

impl StandardLinearSolid {
    /// A relaxed solid.
    pub fn new(stiffness_equilibrium: f64, stiffness_maxwell: f64, relaxation_time: f64) -> Self {
        Self {
            stiffness_equilibrium,
            stiffness_maxwell,
            relaxation_time,
            maxwell_force: Vector3::zeros(),
        }
    }
}

impl BodyWall for StandardLinearSolid {
    /// The equilibrium spring is implicit, and so is the Maxwell arm's response to this step's
    /// velocity: over a step `F₁ ← e^{−dt/τ} F₁ + k₁ τ (1 − e^{−dt/τ}) v` is a damper of
    /// `c = k₁ τ (1 − e^{−dt/τ})` on top of the decaying memory `e^{−dt/τ} F₁` (explicit).
    fn implicit_lateral(&self, dt: f64) -> ImplicitLateral {
        ImplicitLateral {
            stiffness: self.stiffness_equilibrium,
            damping: self.maxwell_gain(dt),
        }
    }
    fn wrench(&self, s: &ShaftState, dt: f64) -> BodyWallWrench {
        // The Maxwell force at the end of the step, predicted with the velocity at its start.
        let decay = (-dt / self.relaxation_time).exp();
        let f1 = self.maxwell_force * decay + s.lateral_velocity() * self.maxwell_gain(dt);
        BodyWallWrench {
            force_world: -s.lateral_offset() * self.stiffness_equilibrium - f1,
            torque_world: Vector3::zeros(),
        }
    }
    fn advance(&mut self, s: &ShaftState, dt: f64) {
        // dF₁/dt = k₁ v − F₁/τ  ⇒  F₁(t+dt) = e^{−dt/τ} F₁ + k₁ τ (1 − e^{−dt/τ}) v, with the
        // velocity the step produced.
        let decay = (-dt / self.relaxation_time).exp();
        self.maxwell_force =
            self.maxwell_force * decay + s.lateral_velocity() * self.maxwell_gain(dt);
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        let arm = if self.stiffness_maxwell > 0.0 {
            0.5 * self.maxwell_force.norm_squared() / self.stiffness_maxwell
        } else {
            0.0
        };
        0.5 * self.stiffness_equilibrium * s.lateral_offset().norm_squared() + arm
    }
    fn reset(&mut self) {
        self.maxwell_force = Vector3::zeros();
    }
}

impl StandardLinearSolid {
    /// `k₁ τ (1 − e^{−dt/τ})`: the Maxwell arm's force per unit velocity over a step.
    fn maxwell_gain(&self, dt: f64) -> f64 {
        -self.stiffness_maxwell * self.relaxation_time * (-dt / self.relaxation_time).exp_m1()
    }
}

/// A moment resisting inclination away from the wall's rest direction:
/// `M = k θ (i × r)/‖i × r‖` with θ the angle between the axis `i` and the rest direction `r`,
/// plus rotational damping on the angular velocity ⟂ to the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InclinationMoment {
    /// Rotational stiffness, N·m/rad.
    pub stiffness: f64,
    /// Rotational damping, N·m·s/rad.
    pub damping: f64,
    /// Direction the instrument has when the wall is unloaded (world, unit).
    pub rest_dir_world: Unit<Vector3<f64>>,
}

impl BodyWall for InclinationMoment {
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let i = s.dir_world.into_inner();
        let axis = i.cross(&self.rest_dir_world);
        let sin = axis.norm();
        let angle = sin.atan2(i.dot(&self.rest_dir_world));
        let elastic = if sin > 1e-12 {
            axis * (self.stiffness * angle / sin)
        } else {
            Vector3::zeros()
        };
        let w = s.angular_velocity_world;
        let w_perp = w - i * w.dot(&i);
        BodyWallWrench {
            force_world: Vector3::zeros(),
            torque_world: elastic - w_perp * self.damping,
        }
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        0.5 * self.stiffness * s.dir_world.angle(&self.rest_dir_world).powi(2)
    }
}

/// Friction of the trocar seal along the shaft: Coulomb `F_c` plus viscous `b`, with a smooth
/// stick–slip transition `F_c·tanh(v/v_s)` when `stick_velocity` `v_s > 0` (a sign function
/// otherwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxialFriction {
    /// Coulomb friction, N (literature: 0.25–3 N).
    pub coulomb: f64,
    /// Viscous friction, N·s/m.
    pub viscous: f64,
    /// Velocity scale of the smooth transition, m/s (0: discontinuous sign).
    pub stick_velocity: f64,
}

impl BodyWall for AxialFriction {
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let v = s.axial_velocity();
        let coulomb = if self.stick_velocity > 0.0 {
            self.coulomb * (v / self.stick_velocity).tanh()
        } else if v != 0.0 {
            self.coulomb * v.signum()
        } else {
            0.0
        };
        BodyWallWrench {
            force_world: -s.dir_world.into_inner() * (coulomb + self.viscous * v),
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, _s: &ShaftState) -> f64 {
        0.0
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
