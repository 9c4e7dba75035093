//! A figure from any tidy CSV (`fulcrum plot`): one line of `y` against `x` per value of a group
//! column, on the rows a filter keeps — a study's table (rows of parameters and results) drawn
//! without a notebook.

use crate::ExperimentError;
use crate::plot::plot_xy_legend;
use plotters::prelude::SeriesLabelPosition;
use std::collections::BTreeMap;
use std::path::Path;

/// The most lines of a figure (one per value of `--group`).
pub const MAX_LINES: usize = 64;
/// The largest magnitude drawn, after its scale (the axes' span must stay finite).
pub const MAX_DRAWN: f64 = 1e100;

/// What to draw from a table.
#[derive(Debug, Clone, Default)]
pub struct TablePlot {
    /// The x column.
    pub x: String,
    /// The y column.
    pub y: String,
    /// One line per value of this column (`None`: one line).
    pub group: Option<String>,
    /// Rows kept: each `(column, value)` must match exactly.
    pub filters: Vec<(String, String)>,
    /// Each axis drawn times its scale (1e3: metres as millimetres).
    pub x_scale: f64,
    /// The y axis's scale.
    pub y_scale: f64,
    /// The figure's caption and axis descriptions.
    pub caption: String,
    /// The x axis's description.
    pub x_desc: String,
    /// The y axis's description.
    pub y_desc: String,
}

/// Reads `csv` and draws `spec` to `png`; returns the number of lines and points drawn. An
/// unknown column, a number that is not one, or no row left by the filters is an error naming
/// the file (and the line and column).
pub fn plot_table(
    csv: &Path,
    spec: &TablePlot,
    png: &Path,
) -> Result<(usize, usize), ExperimentError> {
    let bytes = ExperimentError::read_table(csv)?;
    let mut reader = csv::Reader::from_reader(&bytes[..]);
    let header = reader.headers().map_err(ExperimentError::csv(csv))?.clone();
    let column = |name: &str| column_of(csv, &header, name);
    let columns = Columns {
        x: column(&spec.x)?,
        y: column(&spec.y)?,
        group: spec.group.as_deref().map(column).transpose()?,
        filters: spec
            .filters
            .iter()
            .map(|(c, v)| Ok((column(c)?, v.as_str())))
            .collect::<Result<Vec<_>, ExperimentError>>()?,
    };
    let (order, lines) = read_lines(csv, spec, &columns, &mut reader)?;
    let points: usize = lines.values().map(Vec::len).sum();
    if points == 0 {
        return Err(no_row_to_draw(csv, spec));
    }
    let curves: Vec<(&str, Vec<(f64, f64)>)> = order
        .iter()
        .map(|label| {
            let mut pts = lines[label].clone();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            (label.as_str(), pts)
        })
        .collect();
    plot_xy_legend(
        png,
        &spec.caption,
        (&spec.x_desc, spec.x_scale),
        (&spec.y_desc, spec.y_scale),
        &curves,
        legend_corner(&curves),
    )?;
    Ok((curves.len(), points))
}

/// A figure's points, by line label.
type Lines = BTreeMap<String, Vec<(f64, f64)>>;

/// The columns a plot reads, by index: x, y, the group's, and each filter's with its value.
struct Columns<'a> {
    x: usize,
    y: usize,
    group: Option<usize>,
    filters: Vec<(usize, &'a str)>,
}

/// The index of the one column `name` of `header`: an error when there is none, or more than
/// one.
fn column_of(csv: &Path, header: &csv::StringRecord, name: &str) -> Result<usize, ExperimentError> {
    let found: Vec<usize> = (0..header.len()).filter(|&k| &header[k] == name).collect();
    match found[..] {
        [k] => Ok(k),
        [] => Err(ExperimentError::MissingColumn {
            path: csv.to_owned(),
            column: name.into(),
            header: header.iter().collect::<Vec<_>>().join(","),
        }),
        _ => Err(ExperimentError::Output {
            path: csv.to_owned(),
            message: format!(
                "the header names `{name}` {} times (columns {}): which one is meant?",
                found.len(),
                found
                    .iter()
                    .map(|k| (k + 1).to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }),
    }
}

/// The points of the rows the filters keep, by line label; the labels in the order they first
/// appear (the table's own order).
fn read_lines(
    csv: &Path,
    spec: &TablePlot,
    columns: &Columns<'_>,
    reader: &mut csv::Reader<&[u8]>,
) -> Result<(Vec<String>, Lines), ExperimentError> {
    let mut order: Vec<String> = Vec::new();
    let mut lines: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for (k, record) in reader.records().enumerate() {
        let record = record.map_err(ExperimentError::csv(csv))?;
        let line = k as u64 + 2;
        if !columns
            .filters
            .iter()
            .all(|(c, v)| record.get(*c).is_some_and(|cell| same_value(cell, v)))
        {
            continue;
        }
        let point = point_of(csv, spec, columns, &record, line)?;
        let label = columns
            .group
            .and_then(|g| record.get(g))
            .unwrap_or(&spec.y)
            .to_owned();
        if !lines.contains_key(&label) {
            if order.len() == MAX_LINES {
                return Err(ExperimentError::Output {
                    path: csv.to_owned(),
                    message: format!(
                        "line {line}: column `{}` has more than {MAX_LINES} values: a figure of one line per value would be unreadable (keep fewer rows with --where)",
                        spec.group.as_deref().unwrap_or("")
                    ),
                });
            }
            order.push(label.clone());
        }
        lines.entry(label).or_default().push(point);
    }
    Ok((order, lines))
}

/// The point `(x, y)` of a row (at `line` of the file), both numbers a figure can draw.
fn point_of(
    csv: &Path,
    spec: &TablePlot,
    columns: &Columns<'_>,
    record: &csv::StringRecord,
    line: u64,
) -> Result<(f64, f64), ExperimentError> {
    let number = |c: usize, name: &str| {
        let text = record.get(c).unwrap_or("");
        text.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| ExperimentError::NotANumber {
                path: csv.to_owned(),
                line,
                column: name.into(),
                value: text.into(),
            })
    };
    let point = (number(columns.x, &spec.x)?, number(columns.y, &spec.y)?);
    // Drawn times its scale, and the axis spans the values: both must stay finite (an
    // infinite span hung the plotting backend).
    for (v, scale, name) in [
        (point.0, spec.x_scale, &spec.x),
        (point.1, spec.y_scale, &spec.y),
    ] {
        if !(v * scale).is_finite() || (v * scale).abs() > MAX_DRAWN {
            return Err(ExperimentError::Output {
                path: csv.to_owned(),
                message: format!(
                    "line {line}: column `{name}` = {v:e} is beyond what a figure draws (at most {MAX_DRAWN:e} after its scale {scale:e})"
                ),
            });
        }
    }
    Ok(point)
}

/// No row left to draw (by the filters, when there are some).
fn no_row_to_draw(csv: &Path, spec: &TablePlot) -> ExperimentError {
    ExperimentError::Output {
        path: csv.to_owned(),
        message: format!(
            "no row to draw{}",
            if spec.filters.is_empty() {
                String::new()
            } else {
                let kept: Vec<String> = spec
                    .filters
                    .iter()
                    .map(|(c, v)| format!("{c} = {v}"))
                    .collect();
                format!(" where {}", kept.join(" and "))
            }
        ),
    }
}

/// The upper corner whose third of the x range holds the lower data (the legend covers less).
fn legend_corner(curves: &[(&str, Vec<(f64, f64)>)]) -> SeriesLabelPosition {
    let xs = || curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.0));
    let (lo, hi) = (
        xs().fold(f64::INFINITY, f64::min),
        xs().fold(f64::NEG_INFINITY, f64::max),
    );
    let third = (hi - lo) / 3.0;
    let highest = |keep: &dyn Fn(f64) -> bool| {
        curves
            .iter()
            .flat_map(|(_, c)| c.iter())
            .filter(|p| keep(p.0))
            .map(|p| p.1)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    if highest(&|x| x <= lo + third) > highest(&|x| x >= hi - third) {
        SeriesLabelPosition::UpperRight
    } else {
        SeriesLabelPosition::UpperLeft
    }
}

/// Does a cell hold the `--where` value: the same text, or the same number (`2000` is
/// `2000.0` and `2e3`; `NaN` is `nan`)?
fn same_value(cell: &str, wanted: &str) -> bool {
    cell == wanted
        || matches!(
            (cell.trim().parse::<f64>(), wanted.trim().parse::<f64>()),
            (Ok(a), Ok(b)) if a == b || (a.is_nan() && b.is_nan())
        )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(dir: &Path, text: &str) -> std::path::PathBuf {
        let p = dir.join("t.csv");
        std::fs::write(&p, text).expect("writes");
        p
    }

    fn spec() -> TablePlot {
        TablePlot {
            x: "radius_m".into(),
            y: "max_m".into(),
            group: Some("tip".into()),
            filters: vec![("shape".into(), "ball".into())],
            x_scale: 1e3,
            y_scale: 1e3,
            caption: "c".into(),
            x_desc: "R (mm)".into(),
            y_desc: "max (mm)".into(),
        }
    }

    #[test]
    fn one_line_per_group_on_the_rows_the_filter_keeps() {
        let dir = tempfile::tempdir().expect("a temp dir");
        let csv = table(
            dir.path(),
            "shape,radius_m,tip,max_m\nball,0.02,raw,0.001\nball,0.05,raw,0.0008\ncylinder,0.02,raw,0.5\nball,0.02,ekf,0.0007\n",
        );
        let png = dir.path().join("f.png");
        assert_eq!(plot_table(&csv, &spec(), &png).expect("draws"), (2, 3));
        assert!(std::fs::metadata(&png).expect("a figure").len() > 1000);
    }

    #[test]
    fn a_where_value_matches_the_same_number_in_any_spelling_and_one_point_draws() {
        let dir = tempfile::tempdir().expect("a temp dir");
        let csv = table(
            dir.path(),
            "shape,k,radius_m,tip,max_m\nball,2000.0,0.02,raw,0.001\nball,2e3,0.05,raw,0.0008\nball,20000,0.02,ekf,0.0007\nball,x2000,0.03,ekf,0.0007\n",
        );
        let png = dir.path().join("f.png");
        let mut s = spec();
        s.filters.push(("k".into(), "2000".into()));
        assert_eq!(plot_table(&csv, &s, &png).expect("draws"), (1, 2));
        // One row left: a line of one point (drawn as a dot).
        s.filters.push(("radius_m".into(), "0.020".into()));
        assert_eq!(plot_table(&csv, &s, &png).expect("draws"), (1, 1));
        assert!(same_value("2000.0", "2000") && same_value("raw", "raw"));
        assert!(same_value("NaN", "nan") && !same_value("NaN", "1"));
        assert!(!same_value("x2000", "2000"));
    }

    #[test]
    fn a_missing_column_a_word_for_a_number_and_no_row_are_named() {
        let dir = tempfile::tempdir().expect("a temp dir");
        let png = dir.path().join("f.png");
        let csv = table(dir.path(), "shape,radius_m,tip\nball,0.02,raw\n");
        let e = plot_table(&csv, &spec(), &png)
            .expect_err("no max_m")
            .to_string();
        assert!(
            e.contains("missing column `max_m`") && e.contains("t.csv"),
            "{e}"
        );
        let csv = table(dir.path(), "shape,radius_m,tip,max_m\nball,0.02,raw,deep\n");
        let e = plot_table(&csv, &spec(), &png)
            .expect_err("a word")
            .to_string();
        assert!(
            e.contains("t.csv:2") && e.contains("max_m") && e.contains("deep"),
            "{e}"
        );
        let csv = table(dir.path(), "shape,radius_m,tip,max_m\nball,0.02,raw,NaN\n");
        assert!(
            plot_table(&csv, &spec(), &png).is_err(),
            "NaN is not drawn as a number"
        );
        let csv = table(
            dir.path(),
            "shape,radius_m,tip,max_m\nball,0.02,raw,1e308\nball,0.03,raw,-1e308\n",
        );
        let e = plot_table(&csv, &spec(), &png)
            .expect_err("beyond")
            .to_string();
        assert!(e.contains("line 2") && e.contains("max_m"), "{e}");
        let csv = table(
            dir.path(),
            "shape,radius_m,tip,max_m,tip\nball,0.02,raw,1,x\n",
        );
        let e = plot_table(&csv, &spec(), &png)
            .expect_err("two tips")
            .to_string();
        assert!(e.contains("`tip` 2 times (columns 3, 5)"), "{e}");
        let many: String = (0..70).map(|k| format!("ball,0.02,t{k},0.1\n")).collect();
        let csv = table(dir.path(), &format!("shape,radius_m,tip,max_m\n{many}"));
        let e = plot_table(&csv, &spec(), &png)
            .expect_err("70 lines")
            .to_string();
        assert!(e.contains("more than 64 values"), "{e}");
        let csv = table(dir.path(), "shape,radius_m,tip,max_m\ncube,0.02,raw,0.1\n");
        let e = plot_table(&csv, &spec(), &png)
            .expect_err("nothing kept")
            .to_string();
        assert!(e.contains("no row to draw where shape = ball"), "{e}");
        assert!(!png.exists(), "no figure is left behind by a failed plot");
    }
}
