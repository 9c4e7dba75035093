//! PNG figures labelled like the paper's (plotters, bitmap backend, bundled DejaVu Sans).

use crate::ExperimentError;
use fulcrum_sim::palette::color_for;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The font is bundled and known to parse (a test draws every figure).
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

fn rgb(label: &str) -> RGBColor {
    let [r, g, b] = color_for(label);
    RGBColor(r, g, b)
}

fn plot_err(path: &Path) -> impl Fn(String) -> ExperimentError + '_ {
    move |message| ExperimentError::Plot {
        path: path.to_owned(),
        message,
    }
}

/// Draws a figure at a temporary file beside `path` and publishes it there whole
/// ([`crate::writers::publish`]): a full disk or an error leaves no cut PNG.
fn drawn(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), ExperimentError>,
) -> Result<(), ExperimentError> {
    let name = path
        .file_name()
        .map_or_else(|| "plot.png".into(), |n| n.to_string_lossy().into_owned());
    // The extension stays last: the backend picks the image format from it.
    let tmp = path.with_file_name(format!(".tmp.{name}"));
    match draw(&tmp) {
        Ok(()) => crate::writers::publish(&tmp, path),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// The 960 × 640 white canvas of every figure.
fn canvas(path: &Path) -> Result<DrawingArea<BitMapBackend<'_>, Shift>, ExperimentError> {
    let root = BitMapBackend::new(path, (960, 640)).into_drawing_area();
    root.fill(&WHITE)
        .map_err(|e| plot_err(path)(e.to_string()))?;
    Ok(root)
}

/// The caption, margins and label areas of every figure.
fn chart_builder<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    caption: &str,
) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut b = ChartBuilder::on(root);
    b.caption(caption, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80);
    b
}

/// A line in the colour of `label`, with its legend entry.
fn labelled_line<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    label: &str,
    color: RGBColor,
    points: impl IntoIterator<Item = CT::From>,
    path: &Path,
) -> Result<(), ExperimentError>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
    CT::From: Clone + PartialEq + 'static,
{
    let points: Vec<CT::From> = points.into_iter().collect();
    // A line of one point (or of one point repeated) draws nothing: it gets dots.
    let dot = if points.windows(2).all(|w| w[0] == w[1]) {
        4
    } else {
        0
    };
    chart
        .draw_series(LineSeries::new(points, color.stroke_width(2)).point_size(dot))
        .map_err(|e| plot_err(path)(e.to_string()))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2)));
    Ok(())
}

/// The legend box of every plot.
fn legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    path: &Path,
) -> Result<(), ExperimentError>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| plot_err(path)(e.to_string()))
}

/// One curve of a sweep plot: per level, mean and spread.
pub struct SweepCurve<'a> {
    /// Estimator label.
    pub label: &'a str,
    /// `(level, mean, std)` points.
    pub points: Vec<(f64, f64, f64)>,
}

/// Smallest error drawn on a log axis, m (exact zero-noise estimates sit here).
const LOG_FLOOR: f64 = 1e-6;

/// Error against sweep level, log error axis, mean with ±1 std error bars.
pub fn plot_sweep(
    path: &Path,
    caption: &str,
    x_desc: &str,
    curves: &[SweepCurve<'_>],
) -> Result<(), ExperimentError> {
    drawn(path, |tmp| {
        register_font();
        let err = plot_err(path);
        let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut y1 = LOG_FLOOR * 10.0;
        for c in curves {
            for &(x, m, s) in &c.points {
                x0 = x0.min(x);
                x1 = x1.max(x);
                if (m + s).is_finite() {
                    y1 = y1.max(m + s);
                }
            }
        }
        if !(x1 > x0) {
            x1 = x0 + 1.0;
        }
        let pad = 0.03 * (x1 - x0);
        let root = canvas(tmp)?;
        let mut chart = chart_builder(&root, caption)
            .build_cartesian_2d((x0 - pad)..(x1 + pad), (LOG_FLOOR..y1 * 2.0).log_scale())
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc("fulcrum error [m]")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        for c in curves {
            let color = rgb(c.label);
            let pts: Vec<(f64, f64)> = c
                .points
                .iter()
                .filter(|p| p.1.is_finite())
                .map(|&(x, m, _)| (x, m.max(LOG_FLOOR)))
                .collect();
            labelled_line(&mut chart, c.label, rgb(c.label), pts.clone(), path)?;
            chart
                .draw_series(
                    c.points
                        .iter()
                        .filter(|p| p.1.is_finite())
                        .map(|&(x, m, s)| {
                            ErrorBar::new_vertical(
                                x,
                                (m - s).max(LOG_FLOOR),
                                m.max(LOG_FLOOR),
                                (m + s).max(LOG_FLOOR),
                                color.filled(),
                                8,
                            )
                        }),
                )
                .map_err(|e| err(e.to_string()))?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft, path)?;
        root.present().map_err(|e| err(e.to_string()))
    })
}

/// Error against time for every output, on a linear axis, over `t_range`.
pub fn plot_series(
    path: &Path,
    caption: &str,
    t: &[f64],
    curves: &[(&str, &[f64])],
    t_range: (f64, f64),
    y_max: f64,
) -> Result<(), ExperimentError> {
    drawn(path, |tmp| {
        register_font();
        let err = plot_err(path);
        let root = canvas(tmp)?;
        let mut chart = chart_builder(&root, caption)
            .build_cartesian_2d(t_range.0..t_range.1, 0.0..y_max)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("fulcrum error [m]")
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        for (label, e) in curves {
            let pts = t
                .iter()
                .zip(e.iter())
                .filter(|(ti, ei)| **ti >= t_range.0 && **ti <= t_range.1 && ei.is_finite())
                .map(|(ti, ei)| (*ti, ei.min(y_max)));
            labelled_line(&mut chart, label, rgb(label), pts, path)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, path)?;
        root.present().map_err(|e| err(e.to_string()))
    })
}

/// Box plots (median, quartiles, 1.5 IQR whiskers) of one set of values per label, in the
/// labels' order; values in m, drawn in mm.
pub fn plot_boxes(
    path: &Path,
    caption: &str,
    y_desc: &str,
    groups: &[(&str, Vec<f64>)],
) -> Result<(), ExperimentError> {
    drawn(path, |tmp| {
        register_font();
        let err = plot_err(path);
        let labels: Vec<&str> = groups.iter().map(|(l, _)| *l).collect();
        let y_max = groups
            .iter()
            .flat_map(|(_, v)| v.iter())
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max)
            * 1e3
            * 1.1;
        let root = canvas(tmp)?;
        let mut chart = chart_builder(&root, caption)
            .build_cartesian_2d(labels[..].into_segmented(), 0f32..(y_max.max(1.0) as f32))
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .y_desc(y_desc)
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(s) | SegmentValue::Exact(s) => s.to_string(),
                SegmentValue::Last => String::new(),
            })
            .label_style(("sans-serif", 16))
            .light_line_style(WHITE)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        for (label, values) in groups {
            let mm: Vec<f64> = values
                .iter()
                .filter(|v| v.is_finite())
                .map(|v| v * 1e3)
                .collect();
            if mm.is_empty() {
                continue;
            }
            let q = Quartiles::new(&mm);
            let color = rgb(label);
            chart
                .draw_series(std::iter::once(
                    Boxplot::new_vertical(SegmentValue::CenterOf(label), &q)
                        .width(40)
                        .whisker_width(0.5)
                        .style(color.stroke_width(2)),
                ))
                .map_err(|e| err(e.to_string()))?;
            chart
                .draw_series(mm.iter().map(|v| {
                    Circle::new(
                        (SegmentValue::CenterOf(label), *v as f32),
                        3,
                        color.mix(0.5).filled(),
                    )
                }))
                .map_err(|e| err(e.to_string()))?;
        }
        root.present().map_err(|e| err(e.to_string()))
    })
}

/// One line per label through `(x, y)` points, `y` in m drawn in mm, `x` drawn times `x_scale`
/// (1e3 for metres as mm), with a zero line.
pub fn plot_lines(
    path: &Path,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    x_scale: f64,
    curves: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), ExperimentError> {
    plot_xy(path, caption, (x_desc, x_scale), (y_desc, 1e3), curves)
}

/// One line per label through `(x, y)` points, each axis drawn times its scale (1e3: m as mm),
/// with a zero line.
pub fn plot_xy(
    path: &Path,
    caption: &str,
    x: (&str, f64),
    y: (&str, f64),
    curves: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), ExperimentError> {
    plot_xy_legend(path, caption, x, y, curves, SeriesLabelPosition::UpperLeft)
}

/// [`plot_xy`] with the legend at `legend`.
pub fn plot_xy_legend(
    path: &Path,
    caption: &str,
    (x_desc, x_scale): (&str, f64),
    (y_desc, y_scale): (&str, f64),
    curves: &[(&str, Vec<(f64, f64)>)],
    legend_at: SeriesLabelPosition,
) -> Result<(), ExperimentError> {
    drawn(path, |tmp| {
        register_font();
        let err = plot_err(path);
        let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
        let pts = || curves.iter().flat_map(|(_, c)| c.iter().filter(finite));
        let x_min = pts().map(|p| p.0).fold(0.0f64, f64::min) * x_scale;
        let x_max = pts().map(|p| p.0).fold(0.0f64, f64::max) * x_scale;
        let (y_min, y_max) = pts().fold((0.0f64, 0.0f64), |(lo, hi), p| {
            (lo.min(p.1 * y_scale), hi.max(p.1 * y_scale))
        });
        let pad = ((y_max - y_min) * 0.1).max(0.5);
        let root = canvas(tmp)?;
        let mut chart = chart_builder(&root, caption)
            .build_cartesian_2d(
                x_min..x_max.max(x_min + 1e-9) * 1.02,
                (y_min - pad)..(y_max + pad),
            )
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        chart
            .draw_series(LineSeries::new(
                [(x_min, 0.0), (x_max * 1.02, 0.0)],
                BLACK.mix(0.4).stroke_width(1),
            ))
            .map_err(|e| err(e.to_string()))?;
        let colors = fulcrum_sim::palette::figure_colors(curves.iter().map(|(l, _)| *l));
        for ((label, c), [r, g, b]) in curves.iter().zip(colors) {
            labelled_line(
                &mut chart,
                label,
                RGBColor(r, g, b),
                c.iter()
                    .filter(finite)
                    .map(|p| (p.0 * x_scale, p.1 * y_scale)),
                path,
            )?;
        }
        legend(&mut chart, legend_at, path)?;
        root.present().map_err(|e| err(e.to_string()))
    })
}
