//! The settings a surgeon meets, drawn per episode: a randomized task builds each episode's
//! world from its scene with these values drawn from the episode's seed (within documented
//! ranges), so that a policy must read its observations to succeed (a constant action does not
//! fit every wall). The same seed draws the same setting, bit for bit.

use fulcrum_sim::motion::IncisionMotion;
use fulcrum_sim::scene::{LateralModel, NonNegative, Positive, Scene};
use nalgebra::{Point3, Unit, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::TaskKind;

/// A closed range `[lo, hi]` a value is drawn from uniformly (`lo == hi`: fixed).
pub type Span = [f64; 2];

/// The ranges of a randomized task (SI: m, rad, N/m, s). Each episode draws every value
/// independently from its range; a range of one value fixes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    /// HapticWall: the wall's depth below the incision, m (default: 6–9 cm; the paper: 7.5).
    pub wall_depth: Span,
    /// HapticWall: the wall's tilt from the skin's plane, rad, about a horizontal axis of
    /// uniformly random heading (default: 5–20°). A constant aim fits only the walls whose
    /// slope along it is small (with 0–12°, the best constant still succeeded half the time).
    pub wall_tilt: Span,
    /// The incision's offset from the scene's, in the horizontal plane, m: a radius, at a
    /// uniformly random heading (default: 0–2 cm).
    pub incision_offset: Span,
    /// The instrument's length (wrist point to tip), m (default: 36–44 cm).
    pub instrument_length: Span,
    /// The body wall's lateral stiffness, N/m, for a `linear` or `kelvin-voigt` lateral model
    /// (default: 1000–4000; the scenes' 2000). Other models are left as the scene has them.
    pub body_wall_stiffness: Span,
    /// HapticWall: the scripted warm-up's duration before the approach, s: where on its
    /// circle the tip starts the slide (default: 2.5–3.5 s of a 1 s circle: any phase).
    pub warmup: Span,
    /// FulcrumCircle: the wrist's start, horizontal offset from above the incision, m (a
    /// radius at a random heading; default 0–8 cm).
    pub start_offset: Span,
    /// FulcrumCircle: the wrist's start height above the incision, m (default: 22–28 cm).
    pub start_height: Span,
    /// FulcrumCircle: the incision's breathing amplitude along the skin's normal, m (default:
    /// 0–2 mm).
    pub breathing_amplitude: Span,
    /// FulcrumCircle: the breathing period, s (default: 3–5 s).
    pub breathing_period: Span,
    /// FulcrumCircle: the wrist potentiometers' noise, rad (default: 0.1–0.3°; the paper's
    /// 0.2°).
    pub wrist_noise: Span,
    /// FulcrumCircle: how far below the tip's start the tissue lies, m (default: 1–3 cm):
    /// the tip reaching it ends the episode (`tissue`).
    pub tissue_clearance: Span,
    /// FulcrumCircle: how far the incision drifts sideways (horizontal, at a random heading)
    /// during the episode, m (default: 2–4 cm; the paper's Fig. 3c: 5 cm): an estimate made
    /// once is lost, and the policy must excite the estimator again.
    pub drift: Span,
    /// FulcrumCircle: when the drift starts, s (default: 0.5–1.0 s; it lasts [`DRIFT_S`]).
    pub drift_start: Span,
}

/// How long the incision's drift takes, s (FulcrumCircle, randomized).
pub const DRIFT_S: f64 = 1.0;

impl Default for Ranges {
    /// The default ranges (see each field). One set serves both tasks: each field names the
    /// task that draws it, and the other task leaves it undrawn.
    fn default() -> Self {
        let deg = std::f64::consts::PI / 180.0;
        Self {
            wall_depth: [0.06, 0.09],
            wall_tilt: [5.0 * deg, 20.0 * deg],
            incision_offset: [0.0, 0.02],
            instrument_length: [0.36, 0.44],
            body_wall_stiffness: [1000.0, 4000.0],
            warmup: [2.5, 3.5],
            start_offset: [0.0, 0.08],
            start_height: [0.22, 0.28],
            breathing_amplitude: [0.0, 0.002],
            breathing_period: [3.0, 5.0],
            wrist_noise: [0.1 * deg, 0.3 * deg],
            tissue_clearance: [0.01, 0.03],
            drift: [0.02, 0.04],
            drift_start: [0.5, 1.0],
        }
    }
}

impl Ranges {
    /// The ranges by the names Python gives them (degrees at this edge: `_deg`), with each
    /// range's limits: `(name, range, scale to SI, [least, most] allowed, in the name's unit)`.
    pub fn named(&mut self) -> [(&'static str, &mut Span, f64, Span); 14] {
        let deg = std::f64::consts::PI / 180.0;
        [
            ("wall_depth", &mut self.wall_depth, 1.0, [0.03, 0.15]),
            ("wall_tilt_deg", &mut self.wall_tilt, deg, [0.0, 30.0]),
            (
                "incision_offset",
                &mut self.incision_offset,
                1.0,
                [0.0, 0.05],
            ),
            (
                "instrument_length",
                &mut self.instrument_length,
                1.0,
                [0.25, 0.6],
            ),
            (
                "body_wall_stiffness",
                &mut self.body_wall_stiffness,
                1.0,
                [0.0, 1e5],
            ),
            ("warmup", &mut self.warmup, 1.0, [0.0, 10.0]),
            ("start_offset", &mut self.start_offset, 1.0, [0.0, 0.12]),
            ("start_height", &mut self.start_height, 1.0, [0.15, 0.35]),
            (
                "breathing_amplitude",
                &mut self.breathing_amplitude,
                1.0,
                [0.0, 0.02],
            ),
            (
                "breathing_period",
                &mut self.breathing_period,
                1.0,
                [0.5, 20.0],
            ),
            ("wrist_noise_deg", &mut self.wrist_noise, deg, [0.0, 2.0]),
            (
                "tissue_clearance",
                &mut self.tissue_clearance,
                1.0,
                [0.002, 0.1],
            ),
            ("drift", &mut self.drift, 1.0, [0.0, 0.08]),
            ("drift_start", &mut self.drift_start, 1.0, [0.0, 10.0]),
        ]
    }

    /// Checks every range against its limits (as [`Ranges::set`] does), so that every value
    /// drawn is valid where it goes.
    pub fn check(&mut self) -> Result<(), String> {
        for (name, span, scale, [least, most]) in self.named() {
            let [lo, hi] = *span;
            // (A range set through `set` passes, whatever the rounding of its unit, and is
            // then held to the limits exactly.)
            let slack = 1e-9 * most.abs().max(1.0);
            let (a, b) = (lo / scale, hi / scale);
            *span = [lo.max(least * scale), hi.min(most * scale)];
            if !(a.is_finite()
                && b.is_finite()
                && a <= b
                && a >= least - slack
                && b <= most + slack)
            {
                return Err(format!(
                    "randomize[{name:?}] = [{}, {}] is invalid: it must be [lo, hi] with lo <= hi \
                     within [{}, {}]",
                    fulcrum_sim::scene::number_text(a),
                    fulcrum_sim::scene::number_text(b),
                    fulcrum_sim::scene::number_text(least),
                    fulcrum_sim::scene::number_text(most),
                ));
            }
        }
        // FulcrumCircle: the farthest start, the incision drifted farthest away from it, must
        // leave the tip inside (else such a draw begins or ends withdrawn).
        let reach = self.start_height[1].hypot(self.start_offset[1] + self.drift[1]);
        if reach >= self.instrument_length[0] - 0.02 {
            return Err(format!(
                "randomize[\"start_height\"], [\"start_offset\"] and [\"drift\"] reach {} m from the \
                 incision is invalid: it must be at least 2 cm less than the shortest \
                 instrument_length ({} m)",
                fulcrum_sim::scene::number_text(reach),
                fulcrum_sim::scene::number_text(self.instrument_length[0])
            ));
        }
        Ok(())
    }

    /// Sets the range `name` (Python's name, its unit) to `[lo, hi]`, checked against the
    /// range's limits. `Err` says what is wrong, naming the range and the values.
    pub fn set(&mut self, name: &str, lo: f64, hi: f64) -> Result<(), String> {
        let mut names = Vec::new();
        for (n, span, scale, [least, most]) in self.named() {
            if n != name {
                names.push(n);
                continue;
            }
            if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= least && hi <= most) {
                return Err(format!(
                    "randomize[{name:?}] = [{}, {}] is invalid: it must be [lo, hi] with lo <= hi \
                     within [{}, {}]",
                    fulcrum_sim::scene::number_text(lo),
                    fulcrum_sim::scene::number_text(hi),
                    fulcrum_sim::scene::number_text(least),
                    fulcrum_sim::scene::number_text(most),
                ));
            }
            *span = [lo * scale, hi * scale];
            return Ok(());
        }
        Err(format!(
            "randomize[{name:?}] is invalid: the keys are {}",
            names.join(", ")
        ))
    }
}

/// What one episode drew (SI), as `info`'s `setting` reports it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setting {
    /// The wall's depth below the incision, m (HapticWall).
    pub wall_depth: f64,
    /// The wall's tilt from the skin's plane, rad (HapticWall).
    pub wall_tilt: f64,
    /// The incision's place, m.
    pub incision: [f64; 3],
    /// The instrument's length, m.
    pub instrument_length: f64,
    /// The body wall's lateral stiffness, N/m (NaN: the scene's model, not a linear one). Each
    /// value a task does not draw is NaN.
    pub body_wall_stiffness: f64,
    /// The breathing amplitude, m (FulcrumCircle).
    pub breathing_amplitude: f64,
    /// How far below the tip's start the tissue lies, m (FulcrumCircle).
    pub tissue_clearance: f64,
    /// How far the incision drifts sideways, m (FulcrumCircle).
    pub drift: f64,
}

impl Setting {
    /// Names of [`Setting::values`], in order.
    pub const NAMES: [&'static str; 10] = [
        "wall_depth",
        "wall_tilt",
        "incision_x",
        "incision_y",
        "incision_z",
        "instrument_length",
        "body_wall_stiffness",
        "breathing_amplitude",
        "tissue_clearance",
        "drift",
    ];

    /// The values, in [`Setting::NAMES`] order.
    pub fn values(&self) -> [f64; 10] {
        [
            self.wall_depth,
            self.wall_tilt,
            self.incision[0],
            self.incision[1],
            self.incision[2],
            self.instrument_length,
            self.body_wall_stiffness,
            self.breathing_amplitude,
            self.tissue_clearance,
            self.drift,
        ]
    }
}

fn draw(rng: &mut ChaCha8Rng, [lo, hi]: Span) -> f64 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        // A fixed range draws too (and discards it): fixing one range leaves the other draws
        // of a seed as they were.
        let _: f64 = rng.random_range(0.0..=1.0);
        lo
    }
}

/// A unit vector in the horizontal plane at a uniformly random heading.
fn heading(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let a = rng.random_range(0.0..std::f64::consts::TAU);
    Vector3::new(a.cos(), a.sin(), 0.0)
}

/// The stream of the settings: the episode's seed, kept apart from the world's noise (which
/// the same seed drives).
const STREAM: u64 = 0x5e77_1a65_d00d_f00d;

/// The scene of an episode with `seed`: `base` with the drawn setting, and the setting.
/// Values the ranges cannot make invalid (every range is within its field's limits) are set
/// directly; the caller compiles the scene, which checks the whole again.
pub fn apply(base: &Scene, kind: TaskKind, ranges: &Ranges, seed: u64) -> (Scene, Setting) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ STREAM);
    let mut scene = base.clone();
    // What this task does not draw stays NaN.
    let mut setting = Setting {
        wall_depth: f64::NAN,
        wall_tilt: f64::NAN,
        body_wall_stiffness: f64::NAN,
        breathing_amplitude: f64::NAN,
        tissue_clearance: f64::NAN,
        drift: f64::NAN,
        ..Setting::default()
    };
    // Every value is drawn whatever the task, in one order (a struct's fields are evaluated
    // as written): a range changed leaves the other draws as they were.
    let offset = heading(&mut rng) * draw(&mut rng, ranges.incision_offset);
    let drawn = Drawn {
        offset,
        at: scene.incision.motion.position_world(0.0) + offset,
        length: draw(&mut rng, ranges.instrument_length),
        stiffness: draw(&mut rng, ranges.body_wall_stiffness),
        depth: draw(&mut rng, ranges.wall_depth),
        tilt: draw(&mut rng, ranges.wall_tilt),
        tilt_axis: heading(&mut rng),
        warmup: draw(&mut rng, ranges.warmup),
        start: heading(&mut rng) * draw(&mut rng, ranges.start_offset),
        height: draw(&mut rng, ranges.start_height),
        amplitude: draw(&mut rng, ranges.breathing_amplitude),
        period: draw(&mut rng, ranges.breathing_period),
        noise: draw(&mut rng, ranges.wrist_noise),
        clearance: draw(&mut rng, ranges.tissue_clearance),
        drift: heading(&mut rng) * draw(&mut rng, ranges.drift),
        drift_start: draw(&mut rng, ranges.drift_start),
    };
    scene.robot.instrument_length = Positive::of(drawn.length);
    setting.instrument_length = drawn.length;
    setting.incision = drawn.at.into();
    if let LateralModel::Linear(m) | LateralModel::KelvinVoigt(m) = &mut scene.body_wall.lateral {
        m.stiffness = drawn.stiffness;
        setting.body_wall_stiffness = drawn.stiffness;
    }
    match kind {
        TaskKind::HapticWall => haptic(&mut scene, &mut setting, &drawn),
        TaskKind::Circle => circle(&mut scene, &mut setting, &drawn),
    }
    (scene, setting)
}

/// The values one episode drew, before they are placed in its scene.
struct Drawn {
    offset: Vector3<f64>,
    at: Point3<f64>,
    length: f64,
    stiffness: f64,
    depth: f64,
    tilt: f64,
    tilt_axis: Vector3<f64>,
    warmup: f64,
    start: Vector3<f64>,
    height: f64,
    amplitude: f64,
    period: f64,
    noise: f64,
    clearance: f64,
    drift: Vector3<f64>,
    drift_start: f64,
}

/// HapticWall's: the incision moved, the wall tilted and moved, the warm-up, the start.
fn haptic(scene: &mut Scene, setting: &mut Setting, d: &Drawn) {
    scene.incision.motion = scene.incision.motion.shifted(&d.offset);
    if let Some(w) = scene.virtual_wall.as_mut() {
        let normal = Unit::new_normalize(Vector3::from(w.normal));
        let tilted =
            nalgebra::Rotation3::from_axis_angle(&Unit::new_normalize(d.tilt_axis), d.tilt)
                * normal.into_inner();
        w.normal = tilted.into();
        w.depth_below_incision = Positive::of(d.depth);
        setting.wall_depth = d.depth;
        setting.wall_tilt = d.tilt;
    }
    let mut clearance = 0.02;
    if let Some(fulcrum_sim::agent::AgentSection::Scripted(s)) = scene.agent.as_mut() {
        s.gesture.warmup = d.warmup;
        clearance = s.gesture.warmup_clearance;
    }
    // The start: as the scene has it, moved with the incision; else above the incision
    // along the skin's normal (not the tilted wall's: tilted towards the robot's base,
    // that start is beyond the shoulder's reach), the tip `clearance` above the wall.
    scene.start.wrist_world = Some(match scene.start.wrist_world {
        Some(w) => (Point3::from(w) + d.offset).into(),
        None => {
            let up = Unit::new_normalize(Vector3::from(scene.incision.skin_normal));
            let n = scene.virtual_wall.as_ref().map_or(*up, |w| {
                Unit::new_normalize(Vector3::from(w.normal)).into_inner()
            });
            let cos = n.dot(&up).max(0.5);
            (d.at + up.into_inner() * (d.length - d.depth / cos + clearance)).into()
        }
    });
}

/// FulcrumCircle's: the incision breathing where it was moved and drifting, the start, the
/// noise, the tissue.
fn circle(scene: &mut Scene, setting: &mut Setting, d: &Drawn) {
    scene.incision.motion = IncisionMotion::Drift {
        at: d.at.into(),
        displacement: d.drift.into(),
        t_start: d.drift_start,
        t_end: d.drift_start + DRIFT_S,
        amplitude: d.amplitude,
        period: d.period,
        direction: scene.incision.skin_normal,
    };
    setting.breathing_amplitude = d.amplitude;
    setting.drift = d.drift.norm();
    let up = Unit::new_normalize(Vector3::from(scene.incision.skin_normal));
    let wrist = d.at + d.start + up.into_inner() * d.height;
    scene.start.wrist_world = Some(wrist.into());
    if let Some(t) = scene.controller.target.as_mut() {
        t.center = (Point3::from(t.center) + d.offset).into();
    }
    scene.sensors.wrist_noise_std_deg = NonNegative::of(d.noise.to_degrees());
    setting.tissue_clearance = d.clearance;
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::path::Path;

    fn scene(name: &str) -> Scene {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenes")
            .join(name);
        Scene::load(&path).expect("a bundled scene").into_scene()
    }

    fn within([lo, hi]: Span, v: f64) -> bool {
        (lo..=hi).contains(&v)
    }

    #[test]
    fn the_same_seed_draws_the_same_setting_and_another_seed_another() {
        let base = scene("haptic-wall.toml");
        let r = Ranges::default();
        let (a, sa) = apply(&base, TaskKind::HapticWall, &r, 7);
        let (b, sb) = apply(&base, TaskKind::HapticWall, &r, 7);
        assert_eq!(a, b);
        assert_eq!(sa.values().map(f64::to_bits), sb.values().map(f64::to_bits));
        let (c, sc) = apply(&base, TaskKind::HapticWall, &r, 8);
        assert_ne!(a, c);
        assert_ne!(sa.wall_tilt, sc.wall_tilt);
    }

    #[test]
    fn fixed_ranges_give_the_scene_as_written_but_the_start() {
        let base = scene("haptic-wall.toml");
        let mut r = Ranges::default();
        for (name, [lo, ..]) in [
            ("wall_depth", [0.075, 0.0]),
            ("wall_tilt_deg", [0.0, 0.0]),
            ("incision_offset", [0.0, 0.0]),
            ("instrument_length", [0.4, 0.0]),
            ("body_wall_stiffness", [2000.0, 0.0]),
            ("warmup", [3.0, 0.0]),
        ] {
            r.set(name, lo, lo).expect("in range");
        }
        let (mut drawn, _) = apply(&base, TaskKind::HapticWall, &r, 3);
        // The start is written out (above the incision, the tip the clearance above the wall).
        let start = drawn.start.wrist_world.take().expect("a start");
        assert!((start[2] - (0.4 - 0.075 + 0.02)).abs() < 1e-12, "{start:?}");
        assert_eq!(drawn, base);
    }

    proptest! {
        #[test]
        fn every_drawn_value_is_in_its_range(seed in any::<u64>()) {
            let base = scene("haptic-wall.toml");
            let r = Ranges::default();
            let (s, set) = apply(&base, TaskKind::HapticWall, &r, seed);
            let w = s.virtual_wall.as_ref().expect("a wall");
            let n = Vector3::from(w.normal).normalize();
            // The tilt is the angle between the wall's normal and the skin's (up).
            prop_assert!((n.z.clamp(-1.0, 1.0).acos() - set.wall_tilt).abs() < 1e-9);
            prop_assert!(within(r.wall_tilt, set.wall_tilt));
            prop_assert!(within(r.wall_depth, w.depth_below_incision.get()));
            prop_assert!(within(r.instrument_length, s.robot.instrument_length.get()));
            let at = Vector3::from(set.incision);
            // (The scene's incision is at the origin.)
            prop_assert!(at.xy().norm() <= r.incision_offset[1] + 1e-12);
            prop_assert!(within(r.body_wall_stiffness, set.body_wall_stiffness));
            let circle = scene("circle.toml");
            let (c, cs) = apply(&circle, TaskKind::Circle, &Ranges::default(), seed);
            let rc = Ranges::default();
            prop_assert!(within(rc.breathing_amplitude, cs.breathing_amplitude));
            prop_assert!(within(rc.tissue_clearance, cs.tissue_clearance));
            prop_assert!(within(rc.drift, cs.drift));
            let wrist = Vector3::from(c.start.wrist_world.expect("a start")) - at;
            prop_assert!(within(rc.start_height, wrist.z));
            prop_assert!(wrist.xy().norm() <= rc.start_offset[1] + 1e-12);
            let noise = c.sensors.wrist_noise_std_deg.get().to_radians();
            prop_assert!(noise >= rc.wrist_noise[0] - 1e-12 && noise <= rc.wrist_noise[1] + 1e-12);
        }
    }

    #[test]
    fn fixing_one_range_leaves_the_other_draws_of_a_seed() {
        let base = scene("haptic-wall.toml");
        let r = Ranges::default();
        let mut fixed = r;
        fixed.set("incision_offset", 0.01, 0.01).expect("in range");
        let (_, a) = apply(&base, TaskKind::HapticWall, &r, 3);
        let (_, b) = apply(&base, TaskKind::HapticWall, &fixed, 3);
        assert_eq!(a.instrument_length, b.instrument_length);
        assert_eq!(a.wall_tilt, b.wall_tilt);
        assert_eq!(a.body_wall_stiffness, b.body_wall_stiffness);
        assert!((Vector3::from(b.incision).xy().norm() - 0.01).abs() < 1e-12);
    }

    #[test]
    fn a_drawn_setting_the_world_cannot_be_built_in_names_the_seed_and_the_values() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/haptic-wall.toml");
        let scene = Scene::load(&path).expect("a bundled scene");
        let mut cfg = crate::task::TaskConfig::new(TaskKind::HapticWall);
        let mut r = Ranges::default();
        r.set("instrument_length", 0.6, 0.6).expect("in range");
        r.set("wall_depth", 0.03, 0.03).expect("in range");
        cfg.randomize = Some(r);
        let e = crate::task::TaskEnv::new(&scene, cfg, 5)
            .err()
            .expect("a start beyond the shoulder's reach")
            .to_string();
        assert!(
            e.starts_with("randomize = the setting drawn for seed 5 (wall_depth = 0.03")
                && e.contains("instrument_length = 0.6")
                && e.contains("j_shoulder"),
            "{e}"
        );
    }

    #[test]
    fn ranges_that_cannot_hold_together_are_refused() {
        let mut r = Ranges::default();
        r.set("instrument_length", 0.25, 0.25).expect("in range");
        r.set("start_height", 0.35, 0.35).expect("in range");
        let e = r.check().expect_err("a start beyond the instrument");
        assert!(
            e.contains("start_height") && e.contains("instrument_length"),
            "{e}"
        );
    }

    #[test]
    fn a_range_out_of_its_limits_is_refused_naming_it() {
        let mut r = Ranges::default();
        let e = r.set("wall_tilt_deg", 0.0, 45.0).expect_err("beyond 30°");
        assert!(
            e.contains("randomize[\"wall_tilt_deg\"] = [0, 45]") && e.contains("[0, 30]"),
            "{e}"
        );
        let e = r.set("wall_depth", 0.08, 0.07).expect_err("lo > hi");
        assert!(e.contains("lo <= hi"), "{e}");
        let e = r.set("wall_depth", f64::NAN, 0.07).expect_err("NaN");
        assert!(e.contains("NaN"), "{e}");
        let e = r.set("depth", 0.06, 0.07).expect_err("no such range");
        assert!(e.contains("the keys are wall_depth, wall_tilt_deg"), "{e}");
        // Degrees at the edge, radians inside.
        r.set("wall_tilt_deg", 10.0, 10.0).expect("in range");
        assert!((r.wall_tilt[0] - 10f64.to_radians()).abs() < 1e-15);
        assert_eq!(r.check(), Ok(()));
        r.wall_depth = [-1.0, 0.1];
        assert!(r.check().is_err(), "a range set in code is checked too");
    }
}
