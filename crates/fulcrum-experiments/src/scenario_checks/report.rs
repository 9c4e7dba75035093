//! A report's lines (every expectation's verdict against its bound and baseline), their tally,
//! and the Markdown table for a CI job summary.

use super::*;

/// One line of a report: a scene's expectation (or the scene itself when it did not run).
#[derive(Debug, Clone)]
pub struct ReportCase<'a> {
    /// The scene.
    pub scene: &'a SceneResult,
    /// The check (`None`: the scene's run, when it failed or was interrupted).
    pub check: Option<&'a Check>,
    /// Against the baseline.
    pub comparison: Option<Comparison>,
}

/// A case's verdict in a report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Passed (and did not regress).
    Pass,
    /// An expectation failed, had no value, or regressed against the baseline.
    Fail,
    /// The scene could not run.
    Error,
    /// Not run (interrupted).
    Skipped,
}

impl Verdict {
    /// Its mark in a Markdown report.
    pub fn mark(self) -> &'static str {
        match self {
            Verdict::Pass => "✅",
            Verdict::Fail => "❌",
            Verdict::Error => "💥",
            Verdict::Skipped => "⏭️",
        }
    }
}

impl ReportCase<'_> {
    /// The verdict.
    pub fn verdict(&self) -> Verdict {
        match (&self.scene.outcome, self.check) {
            (SceneOutcome::Error(_), _) => Verdict::Error,
            (SceneOutcome::Interrupted, _) => Verdict::Skipped,
            (SceneOutcome::Ran(_), Some(c)) => {
                if c.status != Status::Pass
                    || matches!(self.comparison, Some(Comparison::Regressed { .. }))
                {
                    Verdict::Fail
                } else {
                    Verdict::Pass
                }
            }
            (SceneOutcome::Ran(_), None) => Verdict::Pass,
        }
    }

    /// The case's name: the expectation's, or `run`.
    pub fn name(&self) -> &str {
        self.check.map_or("run", |c| c.id.as_str())
    }

    /// What to say about it: the value, bound and margin; the baseline; the error.
    pub fn message(&self) -> String {
        match (&self.scene.outcome, self.check) {
            (SceneOutcome::Error(e), _) => e.clone(),
            (SceneOutcome::Interrupted, _) => "not run: interrupted".into(),
            (SceneOutcome::Ran(_), None) => "ran".into(),
            (SceneOutcome::Ran(_), Some(c)) => {
                let mut s = c.message();
                match self.comparison {
                    Some(Comparison::Regressed { base, allowed }) => s.push_str(&format!(
                        "; regressed from the baseline's {} by more than the {} allowed",
                        c.show(base),
                        c.show(allowed)
                    )),
                    Some(Comparison::Improved { base }) => s.push_str(&format!(
                        "; improved on the baseline's {} (save a new baseline to keep it)",
                        c.show(base)
                    )),
                    Some(Comparison::Within { base }) => {
                        s.push_str(&format!("; baseline {}", c.show(base)))
                    }
                    Some(Comparison::New) => s.push_str("; no baseline value"),
                    None => {}
                }
                s
            }
        }
    }
}

/// Every case of `results`, in order, compared with `baseline` when given.
pub fn report_cases<'a>(
    results: &'a [SceneResult],
    baseline: Option<(&Baseline, Tolerance)>,
) -> Vec<ReportCase<'a>> {
    let mut cases = Vec::new();
    for r in results {
        match &r.outcome {
            SceneOutcome::Ran(s) => {
                for c in &s.checks {
                    cases.push(ReportCase {
                        scene: r,
                        check: Some(c),
                        comparison: baseline
                            .and_then(|(b, t)| compare(c, b.get(&r.name, &c.id), t)),
                    });
                }
            }
            _ => cases.push(ReportCase {
                scene: r,
                check: None,
                comparison: None,
            }),
        }
    }
    cases
}

/// Counts of verdicts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tally {
    /// Passed.
    pub passed: usize,
    /// Failed.
    pub failed: usize,
    /// Errors.
    pub errors: usize,
    /// Skipped.
    pub skipped: usize,
}

impl Tally {
    /// Of `cases`.
    pub fn of<'x, 'y: 'x>(cases: impl IntoIterator<Item = &'x ReportCase<'y>>) -> Self {
        let mut t = Self::default();
        for c in cases {
            match c.verdict() {
                Verdict::Pass => t.passed += 1,
                Verdict::Fail => t.failed += 1,
                Verdict::Error => t.errors += 1,
                Verdict::Skipped => t.skipped += 1,
            }
        }
        t
    }

    /// Every case.
    pub fn total(&self) -> usize {
        self.passed + self.failed + self.errors + self.skipped
    }

    /// The totals of a report over `scenes`: `3 scenes, 12 expectations: 11 passed, 1 failed,
    /// 0 errors, 0 skipped`.
    pub fn describe(&self, scenes: usize) -> String {
        format!(
            "{scenes} scenes, {} expectations: {} passed, {} failed, {} errors, {} skipped",
            self.total(),
            self.passed,
            self.failed,
            self.errors,
            self.skipped
        )
    }
}

/// A scene's heading in the terminal report (after a blank line): its name and file, then how
/// many of its expectations passed and how long it ran, the error that kept it from running
/// (a line for stderr), or that it was not run.
pub fn scene_heading(r: &SceneResult) -> String {
    match &r.outcome {
        SceneOutcome::Ran(s) => {
            let failed = s.failed_checks().count();
            format!(
                "\n{} ({}): {} of {} expectations passed, {:.1} s simulated in {:.2} s",
                r.name,
                r.path.display(),
                s.checks.len() - failed,
                s.checks.len(),
                s.simulated,
                r.wall_clock
            )
        }
        SceneOutcome::Error(e) => format!("\n{} ({}): ERROR {e}", r.name, r.path.display()),
        SceneOutcome::Interrupted => {
            format!("\n{} ({}): not run (interrupted)", r.name, r.path.display())
        }
    }
}

/// The comparison with the baseline read from `baseline`, line by line: a heading (after a
/// blank line), then each value that left the tolerance (`FAIL`) or changed otherwise
/// (`note`); or the heading says every value is within it.
pub fn baseline_lines(
    cases: &[ReportCase<'_>],
    baseline: &Path,
    tolerance: Tolerance,
) -> Vec<String> {
    let notes: Vec<_> = cases
        .iter()
        .filter(|c| c.comparison.is_some())
        .filter(|c| !matches!(c.comparison, Some(Comparison::Within { .. })))
        .collect();
    let mut lines = vec![format!(
        "\nagainst the baseline {} (tolerance {tolerance}):{}",
        baseline.display(),
        if notes.is_empty() {
            " every value within it"
        } else {
            ""
        }
    )];
    for c in notes {
        let mark = if c.verdict() == Verdict::Fail {
            "FAIL"
        } else {
            "note"
        };
        lines.push(format!("{mark:<8} {}: {}", c.scene.name, c.message()));
    }
    lines
}

/// The Markdown report (a CI job summary): the totals, then a table of every case.
pub fn summary_markdown(cases: &[ReportCase<'_>], results: &[SceneResult]) -> String {
    let t = Tally::of(cases);
    let scenes = results.len();
    let mut s = format!(
        "## fulcrum test: {} of {} expectations passed in {scenes} scene{}\n\n",
        t.passed,
        t.total(),
        if scenes == 1 { "" } else { "s" }
    );
    if t.failed + t.errors + t.skipped > 0 {
        s.push_str(&format!(
            "{} failed, {} errors, {} skipped.\n\n",
            t.failed, t.errors, t.skipped
        ));
    }
    let with_baseline = cases.iter().any(|c| c.comparison.is_some());
    if with_baseline {
        s.push_str("| | scene | expectation | value | bound | margin | baseline |\n");
        s.push_str("|---|---|---|---|---|---|---|\n");
    } else {
        s.push_str("| | scene | expectation | value | bound | margin |\n");
        s.push_str("|---|---|---|---|---|---|\n");
    }
    let cell = |text: &str| text.replace('|', "\\|").replace('\n', " ");
    for c in cases {
        let mark = c.verdict().mark();
        let (value, bound, margin) = match c.check {
            Some(k) => (
                k.value.map_or("no value".into(), |v| k.show(v)),
                k.bound_shown(),
                k.margin.map_or(String::new(), |m| k.show(m)),
            ),
            None => (c.message(), String::new(), String::new()),
        };
        let baseline = match (c.check, c.comparison) {
            (Some(k), Some(Comparison::Regressed { base, .. })) => {
                format!("regressed (was {})", k.show(base))
            }
            (Some(k), Some(Comparison::Improved { base })) => {
                format!("improved (was {})", k.show(base))
            }
            (Some(k), Some(Comparison::Within { base })) => k.show(base),
            (_, Some(Comparison::New)) => "new".into(),
            _ => String::new(),
        };
        s.push_str(&format!(
            "| {mark} | {} | {} | {} | {} | {} |",
            cell(&c.scene.name),
            cell(c.name()),
            cell(&value),
            cell(&bound),
            cell(&margin),
        ));
        if with_baseline {
            s.push_str(&format!(" {} |", cell(&baseline)));
        }
        s.push('\n');
    }
    s
}
