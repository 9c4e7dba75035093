//! `fulcrum plot`: a figure from a tidy CSV (a study's table, a sweep's rows).

use anyhow::{Result, bail};
use clap::Args;
use fulcrum_experiments::table_plot::{TablePlot, plot_table};
use std::path::PathBuf;

#[derive(Args)]
pub struct PlotArgs {
    /// The CSV (a header row, then one row per point).
    csv: PathBuf,
    /// The x column.
    #[arg(long)]
    x: String,
    /// The y column.
    #[arg(long)]
    y: String,
    /// One line per value of this column.
    #[arg(long)]
    group: Option<String>,
    /// Keep only the rows where COLUMN has VALUE (repeatable: all must hold).
    #[arg(long = "where", value_name = "COLUMN=VALUE")]
    filters: Vec<String>,
    /// The x axis drawn times this (1000: metres as millimetres).
    #[arg(long, default_value_t = 1.0)]
    x_scale: f64,
    /// The y axis drawn times this.
    #[arg(long, default_value_t = 1.0)]
    y_scale: f64,
    /// The figure's caption (default: Y against X).
    #[arg(long)]
    title: Option<String>,
    /// The x axis's description (default: the column).
    #[arg(long)]
    x_label: Option<String>,
    /// The y axis's description (default: the column).
    #[arg(long)]
    y_label: Option<String>,
    /// The PNG to write (its folder must exist).
    #[arg(long)]
    out: PathBuf,
}

pub fn plot(args: PlotArgs) -> Result<()> {
    fulcrum_experiments::writers::guard_inputs([args.csv.as_path()]);
    let png = args
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !png {
        bail!(
            "--out {} is invalid: it must be a .png file",
            args.out.display()
        );
    }
    // A folder that is missing, a file, or not writable is said before anything is read or drawn
    // (the image backend's own error was its Debug chain).
    fulcrum_experiments::writers::writable_file_for("--out", &args.out)?;
    for (flag, v) in [("--x-scale", args.x_scale), ("--y-scale", args.y_scale)] {
        if !(v.is_finite() && v > 0.0 && v <= 1e12) {
            bail!(
                "{flag} = {} is invalid: it must be finite, > 0 and at most 1e12",
                fulcrum_sim::range::number_text(v)
            );
        }
    }
    let filters = args
        .filters
        .iter()
        .map(|f| match f.split_once('=') {
            Some((c, v)) if !c.is_empty() => Ok((c.to_owned(), v.to_owned())),
            _ => bail!("--where {f:?} is invalid: it must be COLUMN=VALUE"),
        })
        .collect::<Result<Vec<_>>>()?;
    let spec = TablePlot {
        caption: args
            .title
            .unwrap_or_else(|| format!("{} against {}", args.y, args.x)),
        x_desc: args.x_label.unwrap_or_else(|| args.x.clone()),
        y_desc: args.y_label.unwrap_or_else(|| args.y.clone()),
        x: args.x,
        y: args.y,
        group: args.group,
        filters,
        x_scale: args.x_scale,
        y_scale: args.y_scale,
    };
    let (lines, points) = plot_table(&args.csv, &spec, &args.out)?;
    outln!(
        "{lines} line{}, {points} point{} from {} -> {}",
        if lines == 1 { "" } else { "s" },
        if points == 1 { "" } else { "s" },
        args.csv.display(),
        args.out.display()
    );
    Ok(())
}
