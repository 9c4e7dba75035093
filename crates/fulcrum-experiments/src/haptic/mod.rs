//! The haptic virtual-wall experiment of Sec. V-D (Fig. 3e–f): simulated subjects slide the tip
//! over a wall the robot renders at one of six tip estimates, and stop when fully inserted or
//! when the contact feels unsafe.

use crate::ExperimentError;
use crate::output::OutputOptions;
use rayon::prelude::*;

mod plan;
mod report;
mod trial;

pub use plan::*;
pub use report::*;
pub use trial::*;

/// Runs every trial of `params` (in parallel; the results do not depend on the thread count),
/// calling `progress` after each. With `out`, writes `haptic_trials.csv`,
/// `haptic_penetration.csv`, `haptic_subjects.csv`, `params.toml`, and with `out.plots`
/// `fig3e.png` and `fig3f.png`; with `out.rrd`, the recording of each trial of the subjects
/// `out.traces` selects (`runs/haptic_<tip>_S<subject>_R<repetition>.rrd`).
pub fn run_haptic_wall(
    params: &HapticParams,
    out: Option<&OutputOptions>,
    progress: impl Fn() + Sync,
) -> Result<HapticResult, ExperimentError> {
    let (scene, subject, stop) = params.base_scene()?;
    if let Some(o) = out {
        o.prepare()?;
    }
    let subjects = draw_subjects(&subject, &stop, params.subjects, params.spread, params.seed);
    let plan = trial_plan(params);
    let results: Vec<(TrialRow, Vec<ProfileRow>)> = plan
        .par_iter()
        .map(|trial| {
            let s = trial_scene(&scene, trial, &subjects[trial.subject])
                .compile(&params.scene)
                .map_err(|e| ExperimentError::Scene(e.into()))?;
            let rrd = out
                .filter(|o| o.rrd && o.traces.wants(trial.subject))
                .map(|o| o.runs_dir().join(format!("{}.rrd", trial_name(trial))));
            let r = run_trial(&s, trial, params.bin, rrd);
            progress();
            r
        })
        .collect::<Result<_, _>>()?;
    let (trials, profiles): (Vec<_>, Vec<_>) = results.into_iter().unzip();
    let result = HapticResult {
        params: params.clone(),
        subjects,
        trials,
        profiles: profiles.into_iter().flatten().collect(),
    };
    if let Some(o) = out {
        write_outputs(&result, &o.dir, o.plots)?;
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fulcrum_sim::agent::{StopCriterion, Subject};
    use std::collections::BTreeSet;

    #[test]
    fn every_subject_does_every_tip_and_repetition_once_in_a_seeded_order() {
        let p = HapticParams::default();
        let plan = trial_plan(&p);
        assert_eq!(plan.len(), 5 * 2 * 6);
        for s in 0..5 {
            let mine: Vec<&Trial> = plan.iter().filter(|t| t.subject == s).collect();
            let mut pairs: Vec<(usize, &str)> = mine
                .iter()
                .map(|t| (t.repetition, t.tip.as_str()))
                .collect();
            pairs.sort();
            pairs.dedup();
            assert_eq!(pairs.len(), 12, "subject {s}");
            assert_eq!(
                mine.iter().map(|t| t.order).collect::<Vec<_>>(),
                (0..12).collect::<Vec<_>>()
            );
            // Paired: one seed per (subject, repetition), whatever the tip.
            for rep in 0..2 {
                let seeds: BTreeSet<u64> = mine
                    .iter()
                    .filter(|t| t.repetition == rep)
                    .map(|t| t.seed)
                    .collect();
                assert_eq!(seeds.len(), 1);
            }
        }
        // Shuffled (not the tip order), and the same shuffle every time.
        let first: Vec<&str> = plan.iter().take(6).map(|t| t.tip.as_str()).collect();
        assert_ne!(first, p.tips.iter().map(String::as_str).collect::<Vec<_>>());
        assert_eq!(plan, trial_plan(&p));
    }

    #[test]
    fn subjects_stay_within_the_spread() {
        let base = Subject::default();
        let stop = StopCriterion::default();
        let subjects = draw_subjects(&base, &stop, 50, 0.25, 7);
        for s in &subjects {
            for (v, b) in [
                (s.subject.stiffness, base.stiffness),
                (s.subject.reaction_delay, base.reaction_delay),
                (s.subject.slide_speed, base.slide_speed),
                (s.stop.threshold, stop.threshold),
            ] {
                assert!(v >= 0.75 * b && v <= 1.25 * b, "{v} vs {b}");
            }
        }
        assert_ne!(subjects[0].subject, subjects[1].subject);
        assert_eq!(subjects, draw_subjects(&base, &stop, 50, 0.25, 7));
        let same = draw_subjects(&base, &stop, 3, 0.0, 7);
        assert!(same.iter().all(|s| s.subject == base));
    }
}
