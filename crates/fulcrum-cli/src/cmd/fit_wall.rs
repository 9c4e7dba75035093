//! `fulcrum fit-wall`: which body-wall model explains a force–deflection record.

use anyhow::Result;
use clap::Args;
use fulcrum_experiments::fit::{Candidate, Fit, fit, predict, read_record};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args)]
pub struct FitWallArgs {
    /// The record (CSV): columns t (s), deflection (m), force (N), optionally velocity (m/s) —
    /// what `fulcrum probe-wall` writes, or a bench measurement.
    data: PathBuf,
    /// The candidate models, comma-separated (default: every model of the scene's registry
    /// that declares how it is fitted).
    #[arg(long, value_delimiter = ',', default_value = default_models())]
    models: Vec<String>,
    /// Output folder: fit-wall.csv (the ranking), fit-wall.toml (a `[body_wall]` per model),
    /// fit-wall.png (the data against every fit).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Do not draw the plot.
    #[arg(long)]
    no_plot: bool,
    /// Fit at most this many samples (default: every sample). A record of more than 20 000
    /// samples is fitted on every k-th sample first and then on every sample from there, at the
    /// record's own rate (1 million samples in 20–50 s for the five models on 2 cores); this
    /// flag decimates the record itself to every k-th sample (velocities from the whole record):
    /// faster, but rate-dependent models are then integrated at the decimated spacing
    /// (approximate when it nears their time constants); the output says so.
    #[arg(long, default_value_t = fulcrum_experiments::fit::MAX_SAMPLES)]
    max_samples: usize,
}

/// The registry's fittable models, comma-separated: clap's default of `--models`.
fn default_models() -> &'static str {
    static LIST: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    LIST.get_or_init(Candidate::default_list)
}

pub fn fit_wall(args: FitWallArgs) -> Result<()> {
    let mut candidates = Vec::new();
    for m in &args.models {
        let c = Candidate::parse(m)?;
        if !candidates.contains(&c) {
            candidates.push(c);
        }
    }
    if args.max_samples < fulcrum_experiments::fit::MIN_SAMPLES {
        anyhow::bail!(
            "--max-samples = {} is invalid: it must be at least {} (the fewest samples a fit takes)",
            args.max_samples,
            fulcrum_experiments::fit::MIN_SAMPLES
        );
    }
    let read = read_record(&args.data)?;
    let recorded = read.len();
    // (`--max-samples` is at least MIN_SAMPLES, checked above.)
    let (samples, stride) = if recorded > args.max_samples {
        fulcrum_experiments::fit::decimate(&read, args.max_samples)
    } else {
        (read, 1)
    };
    if stride > 1 {
        outln!(
            "{}: {recorded} samples, every {stride}-th sample fitted ({} samples; --max-samples {}): rate-dependent models are integrated at that spacing, approximately where it nears their time constants",
            args.data.display(),
            samples.len(),
            args.max_samples
        );
    }
    let coarse = fulcrum_experiments::fit::COARSE_FIT_SAMPLES;
    let long = samples.len() > coarse;
    if long {
        outln!(
            "{}: {} samples: each model is fitted on every {}-th sample first, then on every sample from there (at the record's own rate)",
            args.data.display(),
            samples.len(),
            samples.len().div_ceil(coarse)
        );
    }
    fulcrum_experiments::scene_run::prepare_out_dir(&args.out)?;
    // The outputs may not replace the record (`--out` its own folder): checked before the fits.
    fulcrum_experiments::writers::guard_inputs([args.data.as_path()]);
    for name in ["fit-wall.csv", "fit-wall.toml", "fit-wall.png"] {
        fulcrum_experiments::writers::check_output(&args.out.join(name))?;
    }
    let started = std::time::Instant::now();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<Result<Fit, String>> = candidates
        .par_iter()
        .map(|&c| {
            let result = fit(c, &samples);
            // Progress on a long record (stderr: the ranking on stdout stays in one order).
            if long {
                let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                errln!(
                    "  [{k}/{}] {} {} after {:.1} s",
                    candidates.len(),
                    c.name(),
                    if result.is_ok() { "fitted" } else { "failed" },
                    started.elapsed().as_secs_f64()
                );
            }
            result
        })
        .collect();
    let elapsed = started.elapsed().as_secs_f64();
    let (mut fits, failed): (Vec<Fit>, Vec<String>) =
        results
            .into_iter()
            .fold((Vec::new(), Vec::new()), |(mut ok, mut bad), r| {
                match r {
                    Ok(f) => ok.push(f),
                    Err(e) => bad.push(e),
                }
                (ok, bad)
            });
    if fits.is_empty() {
        for e in &failed {
            outln!("  not fitted: {e}");
        }
        anyhow::bail!(
            "{}: no model could be fitted (see above); nothing written",
            args.data.display()
        );
    }
    fits.sort_by(|a, b| a.aic.total_cmp(&b.aic));
    let best_aic = fits.first().map_or(0.0, |f| f.aic);
    outln!(
        "{}: {} samples, {} models fitted in {:.3} s (Levenberg–Marquardt), ranked by AIC:",
        args.data.display(),
        samples.len(),
        fits.len(),
        elapsed
    );
    outln!(
        "{:>4}  {:<26} {:>12} {:>12} {:>12} {:>8}  parameters (± standard error)",
        "rank",
        "model",
        "RMS [N]",
        "AIC",
        "BIC",
        "ΔAIC"
    );
    let mut csv = String::from("rank,model,parameter,value,std_error,rms_n,aic,bic,converged\n");
    let mut toml = format!(
        "# [body_wall] sections fitted to {} ({} samples), best first by AIC.\n# One TOML file: the best usable fit is its [body_wall] (use the file as it is with\n# `fulcrum sweep --set-file body_wall=fit-wall.toml`, or paste the section into a scene);\n# the others follow as comments: uncomment one in place of it to use it instead.\n",
        args.data.display(),
        samples.len()
    );
    let mut live_section = false;
    for (rank, f) in fits.iter().enumerate() {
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
        outln!(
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
        );
        // A parameter that ran off to infinity (a nested model's limit: δ₀ → ∞ is no stiffening)
        // would not pass a scene's checks: said, and the section commented out.
        let runaway = f
            .params
            .iter()
            .any(|p| !(p.abs() <= fulcrum_sim::scene::MAX_MAGNITUDE));
        let commented = || -> String { f.toml().lines().map(|l| format!("# {l}\n")).collect() };
        let section = if runaway {
            format!(
                "# a parameter ran off to infinity: the data do not show what this model adds (its\n# limit is a simpler model above); not usable as is:\n{}",
                commented()
            )
        } else if live_section {
            commented()
        } else {
            live_section = true;
            f.toml()
        };
        let _ = writeln!(
            toml,
            "\n# {}. {} (RMS {:.4e} N, AIC {:.1})\n{section}",
            rank + 1,
            f.candidate.name(),
            f.rms,
            f.aic,
        );
    }
    for e in &failed {
        outln!("  not fitted: {e}");
    }
    if fits.is_empty() {
        anyhow::bail!("{}: no model could be fitted", args.data.display());
    }
    let csv_path = args.out.join("fit-wall.csv");
    fulcrum_experiments::writers::write_atomically(&csv_path, csv.as_bytes())?;
    let toml_path = args.out.join("fit-wall.toml");
    fulcrum_experiments::writers::write_atomically(&toml_path, toml.as_bytes())?;
    outln!("-> {} (ranking)", csv_path.display());
    outln!(
        "-> {} (the best fit's [body_wall], the others as comments)",
        toml_path.display()
    );
    if !args.no_plot {
        let png = args.out.join("fit-wall.png");
        // At most 2000 points per curve: a plot, not the data.
        let stride = samples.len().div_ceil(2000).max(1);
        let mut curves: Vec<(String, Vec<(f64, f64)>)> = vec![(
            "data".into(),
            samples
                .iter()
                .step_by(stride)
                .map(|s| (s.deflection, s.force))
                .collect(),
        )];
        for f in &fits {
            let pred = predict(&f.candidate.model(&f.params), &samples);
            curves.push((
                f.candidate.name().into(),
                samples
                    .iter()
                    .zip(&pred)
                    .step_by(stride)
                    .map(|(s, p)| (s.deflection, *p))
                    .collect(),
            ));
        }
        let refs: Vec<(&str, Vec<(f64, f64)>)> = curves
            .iter()
            .map(|(l, c)| (l.as_str(), c.clone()))
            .collect();
        fulcrum_experiments::plot::plot_xy(
            &png,
            "body wall: data and fits",
            ("deflection [mm]", 1e3),
            ("force [N]", 1.0),
            &refs,
        )?;
        outln!("-> {}", png.display());
    }
    Ok(())
}
