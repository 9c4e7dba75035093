//! Stability where a stiffness meets a time step. A spring–damper applied explicitly — its force
//! computed from the state at the start of a step and held over it, as the penalty contacts of
//! fixture colliders, the virtual coupling of a live device and the impedances that pull the
//! handle are — is stable under the semi-implicit Euler step rapier takes only while
//!
//! ```text
//! k·h² + 2·b·h < 4·m
//! ```
//!
//! (`k` N/m, `b` N·s/m, `h` the step, s, `m` the mass the force accelerates, kg: the discrete
//! spring–mass–damper's eigenvalues leave the unit circle beyond it). Beyond the bound a scene
//! cannot be integrated at all (a 1e6 N/m collider pushed 52 kN on the first step and shot the
//! instrument through the body) and is refused, naming the field, the value and the bound; past
//! half of it, it is marginal and the world says so ([`crate::world::World::warnings`]).
//!
//! The masses are lower bounds, so that the check never passes what cannot run: at the tip, the
//! instrument alone rotating about the wrist point ([`tip_mass`]); at the wrist point, the links
//! that move with it whatever the actuated joints do ([`wrist_mass`]). The body wall's linear
//! part is integrated implicitly by the trocar joint and needs no bound; the virtual wall's and
//! the fixtures' rendered forces go through the controller's torques, where a stiff wall near
//! full insertion rings as the paper's subjects found (docs/haptic-wall.md): a finding to
//! reproduce, not a setting to refuse.

use crate::arm::{Arm, ArmPose};
use crate::fixtures::{FixtureRenderer, Guards};
use crate::range::number_text;
use crate::scene::{Scene, SceneError};
use nalgebra::{Matrix3, Point3, Unit, Vector3};
use std::path::Path;

/// How close an explicit spring–damper is to its bound: `(k·h² + 2·b·h) / (4·m)`; at 1 or more
/// it cannot be integrated, above [`MARGINAL`] it is marginal.
pub fn explicit_ratio(k: f64, b: f64, mass: f64, h: f64) -> f64 {
    (k * h * h + 2.0 * b * h) / (4.0 * mass)
}

/// Above this share of the bound a spring is marginal: it runs, and the world warns.
pub const MARGINAL: f64 = 0.5;

/// A delayed spring (the scripted subject's, `agent.subject.reaction_delay`) is refused at this
/// many times its passivity bound k·τ < b (see [`check_springs`]).
pub const DELAY_REFUSED: f64 = 4.0;

/// The least mass the instrument presents at its tip, kg: its least moment of inertia about the
/// wrist point across its axis (its own and its centre of mass's offset), over its length
/// squared. The passive wrist lets the instrument rotate about the wrist point, so no lateral
/// force at the tip accelerates less than this, whatever the rest of the arm does.
pub fn tip_mass(arm: &Arm, pose: &ArmPose) -> f64 {
    let last = arm.chain.links.len() - 1;
    let link = &arm.chain.links[last];
    let wrist_link = pose.links_world()[last].inverse() * pose.wrist_world();
    let d = link.com_link - wrist_link;
    let about_wrist = link.inertia_link
        + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * link.mass;
    let a = arm.instrument_axis_link.into_inner();
    let other = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = a.cross(&other).normalize();
    let e2 = a.cross(&e1);
    let (p, q, r) = (
        e1.dot(&(about_wrist * e1)),
        e1.dot(&(about_wrist * e2)),
        e2.dot(&(about_wrist * e2)),
    );
    // The smaller eigenvalue of the 2 × 2 block across the axis.
    let least = 0.5 * (p + r) - (0.25 * (p - r).powi(2) + q * q).sqrt();
    least / arm.instrument_length.powi(2)
}

/// The least mass the arm presents at the wrist point, kg: the links past the last actuated
/// joint's link (the passive wrist and the instrument), which move with the wrist point whatever
/// the joints do.
pub fn wrist_mass(arm: &Arm) -> f64 {
    let last_actuated = arm
        .actuated
        .iter()
        .map(|&d| arm.chain.movable[d])
        .max()
        .unwrap_or(0);
    // links[k + 1] is joints[k]'s child: the last actuated joint's own link turns about it.
    arm.chain.links[(last_actuated + 2).min(arm.chain.links.len())..]
        .iter()
        .map(|l| l.mass)
        .sum()
}

/// An explicit spring–damper of the scene, to be checked.
#[derive(Debug, Clone, Copy)]
pub struct Spring<'a> {
    /// The scene's field of the stiffness.
    pub field: &'a str,
    /// The scene's field of the damping (named when the damping alone breaks the bound).
    pub damping_field: &'a str,
    /// What it must be, with what lets it run (a smaller step, or more substeps where it acts
    /// each one): the error's requirement.
    pub remedy: &'static str,
    /// N/m.
    pub stiffness: f64,
    /// N·s/m.
    pub damping: f64,
    /// The mass it acts on, kg (a lower bound: [`tip_mass`], [`wrist_mass`]).
    pub mass: f64,
    /// What that mass is, in words.
    pub on: &'static str,
    /// The step it is held over, s.
    pub step: f64,
}

/// What the check found.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Within [`MARGINAL`] of its bound.
    Stable,
    /// Runs, close to its bound: the warning.
    Marginal(String),
    /// Beyond its bound: the field that breaks it (the damping's when the damping alone does),
    /// the value with the bound, and what to do (the error's requirement).
    Unstable {
        /// The scene's field.
        field: String,
        /// The value, the mass, the step and the bound, in words.
        value: String,
        /// What lets it run.
        remedy: &'static str,
    },
}

impl Spring<'_> {
    /// Checks the spring against its bound.
    pub fn check(&self) -> Verdict {
        let ratio = explicit_ratio(self.stiffness, self.damping, self.mass, self.step);
        // The damping's share alone: `2·b·h < 4·m` whatever the stiffness.
        let damping_alone = explicit_ratio(0.0, self.damping, self.mass, self.step);
        let bound = (4.0 * self.mass - 2.0 * self.damping * self.step).max(0.0) / self.step.powi(2);
        let said = format!(
            "{} N/m with {} N·s/m, on {} (at least {} kg) held over {} s: {}% of the explicit integration's bound k·h² + 2·b·h < 4·m (the stiffness at most {} N/m)",
            number_text(self.stiffness),
            number_text(self.damping),
            self.on,
            short(self.mass),
            number_text(self.step),
            short(100.0 * ratio),
            short(bound),
        );
        if !(damping_alone < 1.0) {
            Verdict::Unstable {
                field: self.damping_field.to_owned(),
                value: format!(
                    "{} N·s/m on {} (at least {} kg) held over {} s: the damping alone breaks the explicit integration's bound 2·b·h < 4·m (at most {} N·s/m)",
                    number_text(self.damping),
                    self.on,
                    short(self.mass),
                    number_text(self.step),
                    short(2.0 * self.mass / self.step),
                ),
                remedy: self.remedy,
            }
        } else if !(ratio < 1.0) {
            Verdict::Unstable {
                field: self.field.to_owned(),
                value: said,
                remedy: self.remedy,
            }
        } else if ratio > MARGINAL {
            Verdict::Marginal(format!("{}: marginal: {said}", self.field))
        } else {
            Verdict::Stable
        }
    }
}

/// Three significant digits.
fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        format!("{v}")
    } else if !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:.2e}")
    } else {
        let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.digits$}")
    }
}

/// Checks every explicit spring–damper of the scene against its stability bound at the scene's
/// time step ([`crate::stability`]): beyond it, the scene is refused naming the field; close to
/// it, a warning.
pub fn check_springs(
    scene: &Scene,
    scene_path: &Path,
    arm: &Arm,
    pose0: &ArmPose,
) -> Result<Vec<String>, SceneError> {
    let dt = scene.dt.get();
    let substep = dt / scene.physics_substeps.get() as f64;
    let (tip, wrist) = (tip_mass(arm, pose0), wrist_mass(arm));
    let mut springs = Vec::new();
    let fields: Vec<[String; 2]> = (0..scene.fixtures.len())
        .map(|k| {
            [
                format!("fixtures[{k}].collider.stiffness"),
                format!("fixtures[{k}].collider.damping"),
            ]
        })
        .collect();
    for (f, [field, damping_field]) in scene.fixtures.iter().zip(&fields) {
        if let Some(c) = &f.collider {
            // Applied on every physics substep, at the shaft's deepest point: the tip at worst.
            springs.push(Spring {
                field,
                damping_field,
                remedy: "within its explicit integration's stability bound at the scene's step (lower it, raise physics_substeps or lower dt)",
                stiffness: c.stiffness.get(),
                damping: c.damping.get(),
                mass: tip,
                on: "the instrument's tip",
                step: substep,
            });
        }
    }
    let delayed = push_wrist_springs(scene, wrist, dt, &mut springs);
    let mut warnings = Vec::new();
    for s in &springs {
        match s.check() {
            Verdict::Stable => {}
            Verdict::Marginal(w) => warnings.push(format!("{}: {w}", scene_path.display())),
            Verdict::Unstable {
                field,
                value,
                remedy,
            } => {
                return Err(SceneError::Invalid {
                    path: scene_path.to_owned(),
                    field,
                    value,
                    requirement: remedy,
                });
            }
        }
    }
    if let Some(subject) = delayed {
        check_delayed_spring(scene, scene_path, &subject, &mut warnings)?;
    }
    Ok(warnings)
}

/// Pushes the springs on the wrist point (the controller's and the agent's) onto `springs`,
/// and gives the scripted subject, whose spring is delayed.
fn push_wrist_springs(
    scene: &Scene,
    wrist: f64,
    dt: f64,
    springs: &mut Vec<Spring<'_>>,
) -> Option<crate::agent::Subject> {
    // Computed once per control step and held over its substeps: only a smaller dt helps.
    let on_wrist = |field, damping_field, stiffness, damping| Spring {
        field,
        damping_field,
        remedy: "within its explicit integration's stability bound at the scene's dt (lower it, or lower dt: it acts once a step, so physics_substeps do not help)",
        stiffness,
        damping,
        mass: wrist,
        on: "the wrist point",
        step: dt,
    };
    springs.push(on_wrist(
        "controller.stiffness",
        "controller.damping",
        scene.controller.stiffness.get(),
        scene.controller.damping.get(),
    ));
    let mut delayed = None;
    match &scene.agent {
        Some(crate::agent::AgentSection::Live(l)) => {
            springs.push(on_wrist(
                "agent.stiffness",
                "agent.damping",
                l.stiffness.get(),
                l.damping.get(),
            ));
            springs.push(on_wrist(
                "agent.coupling_stiffness",
                "agent.coupling_damping",
                l.coupling_stiffness.get(),
                l.coupling_damping.get(),
            ));
        }
        Some(crate::agent::AgentSection::Scripted(s)) => {
            springs.push(on_wrist(
                "agent.subject.stiffness",
                "agent.subject.damping",
                s.subject.stiffness,
                s.subject.damping,
            ));
            delayed = Some(s.subject);
        }
        Some(crate::agent::AgentSection::Replay(r)) => springs.push(on_wrist(
            "agent.stiffness",
            "agent.damping",
            r.stiffness.get(),
            r.damping.get(),
        )),
        None => {}
    }
    delayed
}

/// The scripted subject's delayed spring against its passivity bound k·τ < b: refused at
/// [`DELAY_REFUSED`] times it, a warning in `warnings` from [`MARGINAL`] of it.
fn check_delayed_spring(
    scene: &Scene,
    scene_path: &Path,
    subject: &crate::agent::Subject,
    warnings: &mut Vec<String>,
) -> Result<(), SceneError> {
    // The subject pulls towards where it saw the handle `reaction_delay` ago: a delayed
    // spring, passive only while the damping on the wrist drains what the delay leaks,
    // k·τ < b (the subject's and the controller's damping).
    let leak = subject.stiffness * subject.reaction_delay;
    let drain = subject.damping + scene.controller.damping.get();
    let said = format!(
        "{} N/m with a reaction delay of {} s leaks as a damping of k·τ = {} N·s/m against {} N·s/m of damping on the wrist (agent.subject.damping + controller.damping)",
        number_text(subject.stiffness),
        number_text(subject.reaction_delay),
        short(leak),
        short(drain)
    );
    // k·τ < b is sufficient, not necessary: past it the subject may still settle (the
    // haptic experiment's spread of subjects reaches 0.8 of it), so it is refused only well
    // beyond it, at DELAY_REFUSED times (measured: 1e4 N/m with 30 ms, twelve times, grew to
    // a 272 N hand force within seconds), and said from MARGINAL of it.
    if !(leak < DELAY_REFUSED * drain) {
        return Err(SceneError::Invalid {
            path: scene_path.to_owned(),
            field: "agent.subject.stiffness".into(),
            value: said,
            requirement: "k·τ below four times the wrist's damping: a delayed spring far beyond k·τ < b pumps energy into the arm (lower the stiffness or the delay, or raise the damping)",
        });
    }
    if leak > MARGINAL * drain {
        warnings.push(format!(
            "{}: agent.subject.stiffness: marginal: {said}",
            scene_path.display()
        ));
    }
    Ok(())
}

/// The most triangles a scene's shaft queries may search, over every fixture with a shaft guard
/// or a collider: a step's cost bounded by what the scene asks (16 closed 100 000-triangle
/// meshes made `check-scene` take 25 s and a 1 s run more than two minutes).
pub const MAX_SHAFT_TRIANGLES: usize = 1_000_000;

/// A shaft query costlier than this, s, a step over all fixtures, is said at load (a step
/// without fixtures costs about 13 µs: docs/speed.md).
pub const SHAFT_QUERY_WARNING_S: f64 = 20e-6;

/// Bounds the shaft queries a step makes on mesh fixtures (shaft guards and colliders: the
/// instrument against the mesh on every step): refuses a scene over [`MAX_SHAFT_TRIANGLES`],
/// and warns with the cost measured at the start pose when a step's queries cost more than
/// [`SHAFT_QUERY_WARNING_S`] (a measured time in a message only: no number of the run depends
/// on it).
pub fn check_shaft_queries(
    scene_path: &Path,
    fixtures: &[FixtureRenderer],
    wrist0: &Point3<f64>,
    dir0: &Unit<Vector3<f64>>,
    arm: &Arm,
    radius: f64,
) -> Result<Vec<String>, SceneError> {
    let queried: Vec<(usize, &FixtureRenderer, usize)> = fixtures
        .iter()
        .enumerate()
        .filter(|(_, f)| f.has_collider() || f.guards() == Guards::Shaft)
        .filter_map(|(k, f)| f.fixture().mesh_triangles().map(|n| (k, f, n)))
        .collect();
    let total: usize = queried.iter().map(|q| q.2).sum();
    if total > MAX_SHAFT_TRIANGLES {
        let (k, _, _) = queried[queried.len() - 1];
        return Err(SceneError::Invalid {
            path: scene_path.to_owned(),
            field: format!("fixtures[{k}]"),
            value: format!(
                "{total} triangles searched by the shaft every step, over {} mesh fixtures with a shaft guard or a collider",
                queried.len()
            ),
            requirement: "at most 1000000 triangles in all (coarser meshes, or guards = \"tip\" without a collider)",
        });
    }
    let tip0 = wrist0 + dir0.into_inner() * arm.instrument_length;
    let mut per_step = 0.0;
    let mut costs = Vec::new();
    for (k, f, n) in &queried {
        const QUERIES: u32 = 8;
        let started = std::time::Instant::now();
        for _ in 0..QUERIES {
            std::hint::black_box(f.fixture().shaft_contact(wrist0, &tip0, radius));
        }
        let each = started.elapsed().as_secs_f64() / f64::from(QUERIES);
        per_step += each;
        costs.push(format!("fixtures[{k}] {n} triangles {:.0} µs", each * 1e6));
    }
    Ok(if per_step > SHAFT_QUERY_WARNING_S {
        vec![format!(
            "{}: the shaft's queries on mesh fixtures cost about {:.0} µs a step, measured at the start pose ({}; a step without fixtures costs about 13 µs): coarser meshes run faster",
            scene_path.display(),
            per_step * 1e6,
            costs.join(", ")
        )]
    } else {
        Vec::new()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The undamped oscillator x'' = −(k/m) x under semi-implicit Euler: bounded below the
    /// bound, growing above it (the closed form the check states).
    fn grows(k: f64, b: f64, m: f64, h: f64) -> bool {
        let (mut x, mut v) = (1e-3, 0.0);
        for _ in 0..10_000 {
            v -= h * (k * x + b * v) / m;
            x += h * v;
        }
        !(x.abs() < 1.0)
    }

    #[test]
    fn the_bound_is_where_semi_implicit_euler_turns_unstable() {
        let (m, h) = (0.02, 1e-3);
        for b in [0.0, 1.0, 5.0] {
            let at = (4.0 * m - 2.0 * b * h) / (h * h);
            assert!(!grows(0.98 * at, b, m, h), "k = {} with b = {b}", 0.98 * at);
            assert!(grows(1.02 * at, b, m, h), "k = {} with b = {b}", 1.02 * at);
            assert!((explicit_ratio(at, b, m, h) - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn a_stiff_spring_is_refused_a_close_one_warned_a_soft_one_passes() {
        let spring = |k| Spring {
            field: "fixtures[0].collider.stiffness",
            damping_field: "fixtures[0].collider.damping",
            remedy: "within its bound",
            stiffness: k,
            damping: 0.0,
            mass: 0.02,
            on: "the instrument's tip",
            step: 1e-3,
        };
        assert_eq!(spring(500.0).check(), Verdict::Stable);
        assert!(matches!(spring(6e4).check(), Verdict::Marginal(m) if m.contains("marginal")));
        match spring(1e6).check() {
            Verdict::Unstable { field, value, .. } => assert!(
                field == "fixtures[0].collider.stiffness" && value.contains("at most 80000 N/m"),
                "{field}: {value}"
            ),
            other => panic!("{other:?}"),
        }
        // A damping that breaks the bound alone is named as the damping, whatever the stiffness.
        let damped = Spring {
            damping: 50.0,
            ..spring(0.0)
        };
        match damped.check() {
            Verdict::Unstable { field, value, .. } => assert!(
                field == "fixtures[0].collider.damping" && value.contains("at most 40.0 N·s/m"),
                "{field}: {value}"
            ),
            other => panic!("{other:?}"),
        }
    }
}
