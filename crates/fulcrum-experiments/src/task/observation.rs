//! The task's observation: its groups, their bounds and, for a task with scaled observations,
//! each group's unit (so that the values a policy reads are of order 1 without a normalising
//! wrapper: SB3's defaults learn from them).

use super::{ActionMode, TaskConfig, TaskEnv, TaskKind};
use nalgebra::Vector3;

/// The units a task's observation is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObservationUnits {
    /// SI: m, N, m/s (the `-v1` tasks).
    Si,
    /// Each group in the unit of its typical size: positions in dm, the felt force in N, the
    /// handle's velocity in dm/s, the estimated penetration in mm, the set point's offset in
    /// cm, the wrist target's offset in units of `max_offset` (the `-v2` tasks). A randomized
    /// task's last group is the same in either units: the wall's unit normal, or the time in s.
    Scaled,
}

impl ObservationUnits {
    /// The name Python gives it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Si => "si",
            Self::Scaled => "scaled",
        }
    }
}

/// One group of the observation: its length, its bound in SI (values are clipped to it) and
/// the factor from SI to the unit it is written in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Group {
    pub(super) len: usize,
    pub(super) bound: f64,
    pub(super) scale: f64,
}

/// Whether a task observes its virtual wall's normal: HapticWall when randomized, where the
/// wall's tilt is drawn per episode. The wall is the guidance system's own virtual fixture (it
/// renders it, and the estimated penetration is measured against it), so its plane is known to
/// the system; without its normal, the tilt's heading is hidden from a memoryless policy (the
/// felt force of soft contact, ~1 N, carries its horizontal part only as ~0.1-0.3 N), and which
/// way to slide decides whether full insertion comes before the instrument lies flat.
pub(super) fn observes_wall_normal(kind: TaskKind, randomized: bool) -> bool {
    kind == TaskKind::HapticWall && randomized
}

/// Whether a task observes the time since its episode began: FulcrumCircle when randomized,
/// whose success is judged at the end of a 3 s budget. A policy that knows how much of its
/// budget is left can time its excitation, and a deterministic one can move on when the state
/// alone would not tell it to (Pardo et al., "Time Limits in Reinforcement Learning", ICML
/// 2018: a time-limited task without the time in its state is not Markov).
pub(super) fn observes_time(kind: TaskKind, randomized: bool) -> bool {
    kind == TaskKind::Circle && randomized
}

/// The observation's groups, in order, for a task of `fulcra` fulcrum and `tips` tip estimates.
pub(super) fn layout(cfg: &TaskConfig, fulcra: usize, tips: usize) -> Vec<Group> {
    let (kind, max_offset, randomized) = (cfg.kind, cfg.max_offset, cfg.randomize.is_some());
    let scaled = cfg.observation == ObservationUnits::Scaled;
    let unit = |si: f64| if scaled { 1.0 / si } else { 1.0 };
    let g = |len: usize, bound: f64, scale: f64| Group { len, bound, scale };
    let mut groups = vec![
        g(3, 2.0, unit(0.1)),
        g(3, 1.0, 1.0),
        g(3 * fulcra, 2.0, unit(0.1)),
        g(3 * tips, 2.0, unit(0.1)),
        g(1 + fulcra + tips, 1.0, 1.0),
    ];
    match kind {
        // Felt handle force, handle velocity, estimated penetration, set point − handle.
        TaskKind::HapticWall => groups.extend([
            g(3, 1000.0, 1.0),
            g(3, 10.0, unit(0.1)),
            g(1, 1.0, unit(0.001)),
            g(3, 1.0, unit(0.01)),
        ]),
        // The wrist target's offset from the start.
        TaskKind::Circle => groups.push(g(3, max_offset, unit(max_offset))),
    }
    // Last, so that every other group keeps its place.
    if observes_wall_normal(kind, randomized) {
        // The virtual wall's unit normal, out of the forbidden side.
        groups.push(g(3, 1.0, 1.0));
    }
    if observes_time(kind, randomized) {
        // The episode's time, s (in s in either units).
        groups.push(g(1, 100.0, 1.0));
    }
    groups
}

/// Each value's factor from SI to its unit, and its bound in that unit (float32), for a task of
/// `fulcra` fulcrum and `tips` tip estimates.
pub(super) fn scales_and_bounds(
    cfg: &TaskConfig,
    fulcra: usize,
    tips: usize,
) -> (Vec<f64>, Vec<f32>) {
    let groups = layout(cfg, fulcra, tips);
    let each = |v: fn(&Group) -> f64| -> Vec<f64> {
        groups
            .iter()
            .flat_map(|g| std::iter::repeat_n(v(g), g.len))
            .collect()
    };
    let scales = each(|g| g.scale);
    let bounds = each(|g| g.bound * g.scale)
        .into_iter()
        .map(|b| b as f32)
        .collect();
    (scales, bounds)
}

impl TaskEnv {
    /// The observation's length.
    pub fn dim(&self) -> usize {
        self.bounds.len()
    }

    /// The observation's bounds, in its units (symmetric: `[−b, b]` per value; the mask is in
    /// [0, 1]).
    pub fn bounds(&self) -> &[f32] {
        &self.bounds
    }

    /// Each value's factor from SI to the unit it is written in (1 for SI observations).
    pub fn scales(&self) -> &[f64] {
        &self.scales
    }

    /// The mask's range in the observation (its values are 0 or 1).
    pub fn mask_range(&self) -> std::ops::Range<usize> {
        let f = self.labels.len();
        let t = self.world.estimators().tip_labels().count();
        let start = 6 + 3 * f + 3 * t;
        start..start + 1 + f + t
    }

    /// Writes the observation (float32, in its units, clipped to [`TaskEnv::bounds`]) into
    /// `out`, of length [`TaskEnv::dim`] (no allocation: it runs once per env step).
    pub fn observe(&self, out: &mut [f32]) {
        let bank = self.world.estimators();
        let ep = &self.episode;
        let mask = self.mask_range();
        let mut set = |k: usize, x: f64| {
            let b = self.bounds[k];
            let lo = if mask.contains(&k) { 0.0 } else { -b };
            let x = x * self.scales[k];
            out[k] = if x.is_finite() {
                (x as f32).clamp(lo, b)
            } else {
                0.0
            };
        };
        let sample = ep.last.as_ref().map(|r| r.sample);
        let valid = sample.is_some_and(|s| {
            s.p_world
                .iter()
                .chain(s.dir_world.iter())
                .all(|x| x.is_finite())
        });
        match (valid, sample) {
            (true, Some(s)) => {
                for (k, &x) in s.p_world.iter().chain(s.dir_world.iter()).enumerate() {
                    set(k, x);
                }
            }
            // Before the first sample or on a lost one: zeros, and 0 in the mask.
            _ => (0..6).for_each(|k| set(k, 0.0)),
        }
        set(mask.start, f64::from(u8::from(valid)));
        // Each estimate's values and its flag in the mask, in one pass over the bank (the tips
        // are computed as they are read).
        let points = bank
            .outputs()
            .iter()
            .map(|o| o.fulcrum_world)
            .chain(bank.tips().map(|(_, t)| t));
        for (g, p) in points.enumerate() {
            let v = p.map_or([0.0; 3], |q| [q.x, q.y, q.z]);
            for (c, x) in v.into_iter().enumerate() {
                set(6 + 3 * g + c, x);
            }
            set(mask.start + 1 + g, f64::from(u8::from(p.is_some())));
        }
        let (tail, len) = self.task_values();
        for (i, &x) in tail[..len].iter().enumerate() {
            set(mask.end + i, x);
        }
        debug_assert_eq!(mask.end + len, out.len());
    }

    /// The task's own values after the mask, in SI (HapticWall: 10, or 13 randomized;
    /// FulcrumCircle: 3, or 4 randomized), and how many there are.
    fn task_values(&self) -> ([f64; 13], usize) {
        let ep = &self.episode;
        let randomized = self.cfg.randomize.is_some();
        let mut v = [0.0; 13];
        let mut n = 0;
        let mut put = |xs: &[f64]| {
            v[n..n + xs.len()].copy_from_slice(xs);
            n += xs.len();
        };
        match self.cfg.kind {
            TaskKind::HapticWall => {
                // Felt handle force, handle velocity, estimated penetration, set point − handle.
                let wall = ep.last.as_ref().and_then(|r| r.wall);
                let felt = wall.map_or_else(Vector3::zeros, |w| w.haptic_force_world);
                put(felt.as_slice());
                put(self.world.handle_velocity_world().as_slice());
                put(&[wall.and_then(|w| w.estimated_penetration).unwrap_or(0.0)]);
                let off = match self.cfg.action {
                    ActionMode::Hand | ActionMode::Tip => {
                        ep.set_point - self.world.truth().wrist_world
                    }
                    ActionMode::Force => Vector3::zeros(),
                };
                put(off.as_slice());
                if observes_wall_normal(self.cfg.kind, randomized) {
                    let n = self
                        .world
                        .virtual_wall()
                        .map_or_else(Vector3::zeros, |w| w.normal_world.into_inner());
                    put(n.as_slice());
                }
            }
            // The wrist target's offset (the command as the response time has it).
            TaskKind::Circle => {
                put(ep.response.as_slice());
                if observes_time(self.cfg.kind, randomized) {
                    put(&[ep.env_steps as f64 / self.cfg.control_hz]);
                }
            }
        }
        (v, n)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Ranges, TaskConfig, TaskEnv, TaskKind};
    use fulcrum_sim::scene::Scene;
    use std::path::Path;

    fn env(kind: TaskKind, scene: &str, randomized: bool, seed: u64) -> TaskEnv {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenes")
            .join(scene);
        let scene = Scene::load(&path).expect("a bundled scene");
        let mut cfg = TaskConfig::new(kind);
        cfg.randomize = randomized.then(Ranges::default);
        TaskEnv::new(&scene, cfg, seed).expect("a valid task")
    }

    fn observe(e: &TaskEnv) -> Vec<f32> {
        let mut out = vec![f32::NAN; e.dim()];
        e.observe(&mut out);
        out
    }

    #[test]
    fn a_randomized_haptic_wall_observes_its_drawn_wall_normal_last() {
        let fixed = env(TaskKind::HapticWall, "haptic-wall.toml", false, 3);
        let mut drawn = env(TaskKind::HapticWall, "haptic-wall.toml", true, 3);
        assert_eq!(drawn.dim(), fixed.dim() + 3);
        for seed in [3, 4] {
            drawn.reset(seed).expect("a reset");
            let n = drawn.world.virtual_wall().expect("a wall").normal_world;
            // Tilted by the drawn tilt (5-20°): not the scene's vertical normal.
            assert!(n.z < (5.0f64).to_radians().cos() && n.z > (20.0f64).to_radians().cos());
            let o = observe(&drawn);
            assert_eq!(&o[o.len() - 3..], &[n.x as f32, n.y as f32, n.z as f32]);
        }
    }

    #[test]
    fn a_randomized_circle_observes_the_time_since_its_episode_began_last() {
        let fixed = env(TaskKind::Circle, "circle.toml", false, 1);
        let mut drawn = env(TaskKind::Circle, "circle.toml", true, 1);
        assert_eq!(drawn.dim(), fixed.dim() + 1);
        let period = 1.0 / drawn.config().control_hz;
        for k in 0..4u32 {
            let o = observe(&drawn);
            assert_eq!(o[o.len() - 1], (f64::from(k) * period) as f32);
            drawn.step(&[0.0; 3]).expect("a step");
        }
        drawn.reset(2).expect("a reset");
        assert_eq!(observe(&drawn).last(), Some(&0.0));
    }
}
