//! `fulcrum fit-wall`: which body-wall model explains a force–deflection record.

use anyhow::Result;
use clap::Args;
use fulcrum_experiments::fit::{Candidate, Fit, Sample, fit, read_record};
use fulcrum_experiments::fit_report::{fit_report, plot_fits, record_notes};
use rayon::prelude::*;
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
    let candidates = candidates(&args.models)?;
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
    for line in record_notes(
        &args.data,
        recorded,
        samples.len(),
        stride,
        args.max_samples,
    ) {
        outln!("{line}");
    }
    fulcrum_experiments::scene_run::prepare_out_dir(&args.out)?;
    // The outputs may not replace the record (`--out` its own folder): checked before the fits.
    fulcrum_experiments::writers::guard_inputs([args.data.as_path()]);
    for name in ["fit-wall.csv", "fit-wall.toml", "fit-wall.png"] {
        fulcrum_experiments::writers::check_output(&args.out.join(name))?;
    }
    let (mut fits, failed, elapsed) = fit_all(&candidates, &samples);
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
    let report = fit_report(&args.data, samples.len(), &fits, elapsed);
    for line in &report.table {
        outln!("{line}");
    }
    for e in &failed {
        outln!("  not fitted: {e}");
    }
    let csv_path = args.out.join("fit-wall.csv");
    fulcrum_experiments::writers::write_atomically(&csv_path, report.csv.as_bytes())?;
    let toml_path = args.out.join("fit-wall.toml");
    fulcrum_experiments::writers::write_atomically(&toml_path, report.toml.as_bytes())?;
    outln!("-> {} (ranking)", csv_path.display());
    outln!(
        "-> {} (the best fit's [body_wall], the others as comments)",
        toml_path.display()
    );
    if !args.no_plot {
        let png = args.out.join("fit-wall.png");
        plot_fits(&png, &samples, &fits)?;
        outln!("-> {}", png.display());
    }
    Ok(())
}

/// The models of `--models`, each once, in the order given.
fn candidates(models: &[String]) -> Result<Vec<Candidate>> {
    let mut candidates = Vec::new();
    for m in models {
        let c = Candidate::parse(m)?;
        if !candidates.contains(&c) {
            candidates.push(c);
        }
    }
    Ok(candidates)
}

/// Fits every candidate in parallel: the fits, the errors of the models that could not be
/// fitted (in the candidates' order), and the seconds it took. On a long record each model
/// says when it is done (on stderr: the ranking on stdout stays in one order).
fn fit_all(candidates: &[Candidate], samples: &[Sample]) -> (Vec<Fit>, Vec<String>, f64) {
    let long = samples.len() > fulcrum_experiments::fit::COARSE_FIT_SAMPLES;
    let started = std::time::Instant::now();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<Result<Fit, String>> = candidates
        .par_iter()
        .map(|&c| {
            let result = fit(c, samples);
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
    let (fits, failed): (Vec<Fit>, Vec<String>) =
        results
            .into_iter()
            .fold((Vec::new(), Vec::new()), |(mut ok, mut bad), r| {
                match r {
                    Ok(f) => ok.push(f),
                    Err(e) => bad.push(e),
                }
                (ok, bad)
            });
    (fits, failed, elapsed)
}
