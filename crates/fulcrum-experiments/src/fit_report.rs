//! What `fulcrum fit-wall` says and writes of its fits ([`crate::fit`]): how a long record is
//! fitted, the ranking by AIC (the table printed, `fit-wall.csv`), the fitted `[body_wall]`
//! sections (`fit-wall.toml`) and the plot of the data against every fit.

use crate::ExperimentError;
use crate::fit::{COARSE_FIT_SAMPLES, Fit, Sample, predict};
use std::fmt::Write as _;
use std::path::Path;

/// What is said of the record before the fits, line by line: that `--max-samples` decimated
/// it (`recorded` samples read, every `stride`-th kept: `fitted`), and that a record longer
/// than [`COARSE_FIT_SAMPLES`] is fitted coarse first.
pub fn record_notes(
    data: &Path,
    recorded: usize,
    fitted: usize,
    stride: usize,
    max_samples: usize,
) -> Vec<String> {
    let mut lines = Vec::new();
    if stride > 1 {
        lines.push(format!(
            "{}: {recorded} samples, every {stride}-th sample fitted ({fitted} samples; --max-samples {max_samples}): rate-dependent models are integrated at that spacing, approximately where it nears their time constants",
            data.display(),
        ));
    }
    if fitted > COARSE_FIT_SAMPLES {
        lines.push(format!(
            "{}: {fitted} samples: each model is fitted on every {}-th sample first, then on every sample from there (at the record's own rate)",
            data.display(),
            fitted.div_ceil(COARSE_FIT_SAMPLES)
        ));
    }
    lines
}

/// The ranking of a record's fits, as printed and as written.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// The table printed, line by line: a heading, the columns, a row per model.
    pub table: Vec<String>,
    /// `fit-wall.csv`: a row per model and parameter.
    pub csv: String,
    /// `fit-wall.toml`: the best usable fit's `[body_wall]`, the others as comments.
    pub toml: String,
}

/// The report of `fits` (sorted best first by AIC) of the record `data` of `samples` samples,
/// fitted in `elapsed` s.
pub fn fit_report(data: &Path, samples: usize, fits: &[Fit], elapsed: f64) -> FitReport {
    let best_aic = fits.first().map_or(0.0, |f| f.aic);
    let mut table = vec![
        format!(
            "{}: {} samples, {} models fitted in {:.3} s (Levenberg–Marquardt), ranked by AIC:",
            data.display(),
            samples,
            fits.len(),
            elapsed
        ),
        format!(
            "{:>4}  {:<26} {:>12} {:>12} {:>12} {:>8}  parameters (± standard error)",
            "rank", "model", "RMS [N]", "AIC", "BIC", "ΔAIC"
        ),
    ];
    let mut csv = String::from("rank,model,parameter,value,std_error,rms_n,aic,bic,converged\n");
    let mut toml = format!(
        "# [body_wall] sections fitted to {} ({} samples), best first by AIC.\n# One TOML file: the best usable fit is its [body_wall] (use the file as it is with\n# `fulcrum sweep --set-file body_wall=fit-wall.toml`, or paste the section into a scene);\n# the others follow as comments: uncomment one in place of it to use it instead.\n",
        data.display(),
        samples
    );
    let mut live_section = false;
    for (rank, f) in fits.iter().enumerate() {
        let shown = parameter_rows(rank, f, &mut csv);
        table.push(format!(
            "{:>4}  {:<26} {:>12.5e} {:>12.1} {:>12.1} {:>8.1}  {}{}",
            rank + 1,
            f.candidate.name(),
            f.rms,
            f.aic,
            f.bic,
            f.aic - best_aic,
            shown.join(", "),
            if f.converged {
                ""
            } else {
                " (did not converge)"
            }
        ));
        let _ = writeln!(
            toml,
            "\n# {}. {} (RMS {:.4e} N, AIC {:.1})\n{}",
            rank + 1,
            f.candidate.name(),
            f.rms,
            f.aic,
            toml_section(f, &mut live_section),
        );
    }
    FitReport { table, csv, toml }
}

/// The CSV rows of a fit's parameters (appended to `csv`), and each as shown in the table:
/// `name = value ± standard error unit`.
fn parameter_rows(rank: usize, f: &Fit, csv: &mut String) -> Vec<String> {
    let mut shown = Vec::new();
    for ((name, unit), (p, se)) in f
        .candidate
        .parameters()
        .iter()
        .zip(f.params.iter().zip(&f.std_errors))
    {
        // A standard error the data do not determine is "undetermined", never NaN.
        let se_text = se.map_or("undetermined".into(), |se| format!("{se:.2e}"));
        shown.push(format!("{name} = {p:.5e} ± {se_text} {unit}"));
        let _ = writeln!(
            csv,
            "{},{},{name},{p:?},{},{:?},{:?},{:?},{}",
            rank + 1,
            f.candidate.name(),
            se.map_or(String::new(), |se| format!("{se:?}")),
            f.rms,
            f.aic,
            f.bic,
            f.converged
        );
    }
    shown
}

/// A fit's `[body_wall]` section in the TOML: the first usable one as it is (`live_section`
/// is then set), the others commented out.
fn toml_section(f: &Fit, live_section: &mut bool) -> String {
    // A parameter that ran off to infinity (a nested model's limit: δ₀ → ∞ is no stiffening)
    // would not pass a scene's checks: said, and the section commented out.
    let runaway = f
        .params
        .iter()
        .any(|p| !(p.abs() <= fulcrum_sim::scene::MAX_MAGNITUDE));
    let commented = || -> String { f.toml().lines().map(|l| format!("# {l}\n")).collect() };
    if runaway {
        format!(
            "# a parameter ran off to infinity: the data do not show what this model adds (its\n# limit is a simpler model above); not usable as is:\n{}",
            commented()
        )
    } else if *live_section {
        commented()
    } else {
        *live_section = true;
        f.toml()
    }
}

/// Draws the data against every fit's prediction, force over deflection, to `png` (at most
/// 2000 points per curve: a plot, not the data).
pub fn plot_fits(png: &Path, samples: &[Sample], fits: &[Fit]) -> Result<(), ExperimentError> {
    let stride = samples.len().div_ceil(2000).max(1);
    let mut curves: Vec<(&str, Vec<(f64, f64)>)> = vec![(
        "data",
        samples
            .iter()
            .step_by(stride)
            .map(|s| (s.deflection, s.force))
            .collect(),
    )];
    for f in fits {
        let pred = predict(&f.candidate.model(&f.params), samples);
        curves.push((
            f.candidate.name(),
            samples
                .iter()
                .zip(&pred)
                .step_by(stride)
                .map(|(s, p)| (s.deflection, *p))
                .collect(),
        ));
    }
    crate::plot::plot_xy(
        png,
        "body wall: data and fits",
        ("deflection [mm]", 1e3),
        ("force [N]", 1.0),
        &curves,
    )
}
