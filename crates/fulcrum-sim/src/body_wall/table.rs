//! A lateral wall from a measured force–deflection curve.

use super::{BodyWall, BodyWallWrench, ImplicitLateral, Invalid, ShaftState};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The most rows of a table.
pub const MAX_TABLE_ROWS: usize = 100_000;

/// A lateral wall given by its force–deflection curve `F(δ)`, δ ≥ 0: monotone piecewise-cubic
/// (Fritsch–Carlson PCHIP: shape-preserving, it never overshoots between points, so a monotone
/// table gives a monotone force), odd in the deflection (`F` points back along δ⃗), extended
/// linearly beyond the last point with the end slope; plus optional viscous damping. A first
/// point at δ > 0 is joined to (0, 0). The stored energy is `∫₀^δ F` (exact: Simpson's rule on
/// each cubic). To the implicit trocar joint it declares its slope at the last deflection.
///
/// Scene: `lateral = { kind = "table", file = "walls/porcine.csv", damping = 5.0 }` (a CSV with
/// columns `deflection` in m and `force` in N, relative to the scene file), or the points inline:
/// `points = [[0.0, 0.0], [0.002, 3.0], [0.004, 8.0]]`. A file that is not monotone, not finite
/// or not a table is an error naming its line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceTable {
    /// The CSV, relative to the scene file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    /// The points `[δ in m, F in N]`, inline (instead of `file`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<[f64; 2]>>,
    /// Lateral damping, N·s/m (default: 0).
    #[serde(default)]
    pub damping: f64,
    /// The curve (built from `points` or read from `file` when the scene is loaded).
    #[serde(skip)]
    curve: Option<Arc<Curve>>,
    /// The last step's deflection, m.
    #[serde(skip)]
    last_deflection: f64,
}

/// A table that cannot be used: where and why.
#[derive(Debug, Clone, PartialEq)]
pub struct TableError {
    /// `file:line`, `file` or `points[k]`.
    pub at: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for TableError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.at, self.message)
    }
}

/// The monotone cubic through the points.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Slopes at the points (Fritsch–Carlson).
    slope: Vec<f64>,
    /// `∫₀^{xᵢ} F`.
    energy: Vec<f64>,
}

impl Curve {
    /// The curve through `points` (`[δ, F]`), or what is wrong with them (by index).
    pub fn new(points: &[[f64; 2]]) -> Result<Self, (usize, String)> {
        if points.len() > MAX_TABLE_ROWS {
            return Err((MAX_TABLE_ROWS, format!("more than {MAX_TABLE_ROWS} points")));
        }
        let mut x: Vec<f64> = Vec::with_capacity(points.len() + 1);
        let mut y: Vec<f64> = Vec::with_capacity(points.len() + 1);
        for (k, &[d, f]) in points.iter().enumerate() {
            if !(d.is_finite() && f.is_finite()) {
                return Err((k, format!("deflection {d}, force {f}: not finite")));
            }
            if d.abs() > 1.0 || f.abs() > 1e6 {
                return Err((
                    k,
                    format!("deflection {d} m, force {f} N: beyond 1 m or 1 MN"),
                ));
            }
            if k == 0 {
                if d < 0.0 {
                    return Err((k, format!("deflection {d} m: the table starts at δ ≥ 0")));
                }
                if d == 0.0 && f != 0.0 {
                    return Err((k, format!("force {f} N at zero deflection: it must be 0")));
                }
                if d > 0.0 {
                    // Joined to the origin.
                    x.push(0.0);
                    y.push(0.0);
                }
            }
            if let (Some(&px), Some(&py)) = (x.last(), y.last()) {
                if d <= px {
                    return Err((
                        k,
                        format!("deflection {d} m after {px} m: it must increase"),
                    ));
                }
                if f < py {
                    return Err((
                        k,
                        format!("force {f} N after {py} N: the curve must not decrease (monotone)"),
                    ));
                }
            }
            x.push(d);
            y.push(f);
        }
        if x.len() < 2 {
            return Err((points.len(), "fewer than 2 points".into()));
        }
        let slope = fritsch_carlson(&x, &y);
        let mut energy = vec![0.0; x.len()];
        for i in 1..x.len() {
            energy[i] = energy[i - 1] + simpson(&x, &y, &slope, i - 1, x[i]);
        }
        Ok(Self {
            x,
            y,
            slope,
            energy,
        })
    }

    fn interval(&self, d: f64) -> usize {
        // The interval [xᵢ, xᵢ₊₁] holding d (d within the table).
        self.x
            .partition_point(|&xi| xi <= d)
            .clamp(1, self.x.len() - 1)
            - 1
    }

    /// `F(δ)` for δ ≥ 0, N.
    pub fn force(&self, d: f64) -> f64 {
        let n = self.x.len() - 1;
        if d >= self.x[n] {
            return self.y[n] + self.slope[n] * (d - self.x[n]);
        }
        hermite(&self.x, &self.y, &self.slope, self.interval(d), d).0
    }

    /// `dF/dδ` at δ ≥ 0, N/m.
    pub fn slope(&self, d: f64) -> f64 {
        let n = self.x.len() - 1;
        if d >= self.x[n] {
            return self.slope[n];
        }
        hermite(&self.x, &self.y, &self.slope, self.interval(d), d).1
    }

    /// `∫₀^δ F`, J.
    pub fn energy(&self, d: f64) -> f64 {
        let n = self.x.len() - 1;
        if d >= self.x[n] {
            let e = d - self.x[n];
            return self.energy[n] + self.y[n] * e + 0.5 * self.slope[n] * e * e;
        }
        let i = self.interval(d);
        self.energy[i] + simpson(&self.x, &self.y, &self.slope, i, d)
    }
}

/// The cubic Hermite on interval `i` at `d`: value and derivative.
fn hermite(x: &[f64], y: &[f64], m: &[f64], i: usize, d: f64) -> (f64, f64) {
    let h = x[i + 1] - x[i];
    let t = (d - x[i]) / h;
    let (t2, t3) = (t * t, t * t * t);
    let value = (2.0 * t3 - 3.0 * t2 + 1.0) * y[i]
        + (t3 - 2.0 * t2 + t) * h * m[i]
        + (-2.0 * t3 + 3.0 * t2) * y[i + 1]
        + (t3 - t2) * h * m[i + 1];
    let derivative = ((6.0 * t2 - 6.0 * t) * y[i] + (-6.0 * t2 + 6.0 * t) * y[i + 1]) / h
        + (3.0 * t2 - 4.0 * t + 1.0) * m[i]
        + (3.0 * t2 - 2.0 * t) * m[i + 1];
    (value, derivative)
}

/// `∫_{xᵢ}^{b} F` on interval `i`: Simpson's rule, exact for the cubic.
fn simpson(x: &[f64], y: &[f64], m: &[f64], i: usize, b: f64) -> f64 {
    let a = x[i];
    let f = |d: f64| hermite(x, y, m, i, d).0;
    (b - a) / 6.0 * (f(a) + 4.0 * f(0.5 * (a + b)) + f(b))
}

/// Fritsch–Carlson slopes (as scipy's `PchipInterpolator`): the weighted harmonic mean of the
/// neighbouring secants inside (0 where the data are flat on a side), a one-sided three-point
/// estimate at the ends limited so the curve stays monotone. Written out here (about 30 lines):
/// the crates that have it bring a whole scientific stack.
fn fritsch_carlson(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    let secant: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    if n == 2 {
        return vec![secant[0]; 2];
    }
    let mut m = vec![0.0; n];
    for i in 1..n - 1 {
        let (s0, s1) = (secant[i - 1], secant[i]);
        if s0 > 0.0 && s1 > 0.0 {
            let (w0, w1) = (2.0 * h[i] + h[i - 1], h[i] + 2.0 * h[i - 1]);
            m[i] = (w0 + w1) / (w0 / s0 + w1 / s1);
        }
    }
    let end = |h0: f64, h1: f64, s0: f64, s1: f64| {
        let d = ((2.0 * h0 + h1) * s0 - h0 * s1) / (h0 + h1);
        if d.signum() != s0.signum() || s0 == 0.0 {
            0.0
        } else if s0.signum() != s1.signum() && d.abs() > 3.0 * s0.abs() {
            3.0 * s0
        } else {
            d
        }
    };
    m[0] = end(h[0], h[1], secant[0], secant[1]);
    m[n - 1] = end(h[n - 2], h[n - 3], secant[n - 2], secant[n - 3]);
    m
}

impl ForceTable {
    /// A table wall with these points.
    pub fn from_points(points: Vec<[f64; 2]>, damping: f64) -> Result<Self, TableError> {
        let mut t = Self {
            file: None,
            points: Some(points),
            damping,
            curve: None,
            last_deflection: 0.0,
        };
        t.resolve(Path::new("."))?;
        Ok(t)
    }

    /// Builds the curve: from `points`, or by reading `file` (relative to `scene_dir`).
    pub fn resolve(&mut self, scene_dir: &Path) -> Result<(), TableError> {
        let curve = match (&self.file, &self.points) {
            (Some(_), Some(_)) => {
                return Err(TableError {
                    at: "body_wall.lateral".into(),
                    message: "give `file` or `points`, not both".into(),
                });
            }
            (None, None) => {
                return Err(TableError {
                    at: "body_wall.lateral".into(),
                    message: "give `file` (a CSV of deflection, force) or `points`".into(),
                });
            }
            (None, Some(p)) => Curve::new(p).map_err(|(k, message)| TableError {
                at: format!("body_wall.lateral.points[{k}]"),
                message,
            })?,
            (Some(f), None) if f.as_os_str().is_empty() => {
                return Err(TableError {
                    at: "body_wall.lateral.file".into(),
                    message:
                        "empty: give the path of a CSV of deflection, force (relative to the scene)"
                            .into(),
                });
            }
            (Some(f), None) => {
                let path = scene_dir.join(f);
                let in_file = |at: String| format!("body_wall.lateral.file: {at}");
                let points = read_table(&path).map_err(|e| TableError {
                    at: in_file(e.at),
                    message: e.message,
                })?;
                // Lines: the header is line 1, point k is line k + 2.
                Curve::new(&points).map_err(|(k, message)| TableError {
                    at: in_file(format!("{}:{}", path.display(), k + 2)),
                    message,
                })?
            }
        };
        self.curve = Some(Arc::new(curve));
        Ok(())
    }

    /// Checks the parameters (the curve itself is checked when it is built).
    pub fn validate(&self) -> Result<(), Invalid> {
        if self.curve.is_none() {
            return Err(Invalid {
                field: "file",
                value: f64::NAN,
                requirement: "read with the scene (Scene::load reads a table's file)",
            });
        }
        Invalid::non_negative("damping", self.damping)
    }

    /// The curve (after [`ForceTable::resolve`]).
    pub fn curve(&self) -> Option<&Curve> {
        self.curve.as_deref()
    }
}

/// Reads `deflection,force` rows; an error names the file and line.
fn read_table(path: &Path) -> Result<Vec<[f64; 2]>, TableError> {
    let at = |line: u64| format!("{}:{line}", path.display());
    // The cap counts the bytes read, not the size the file system reports (a device reports 0).
    let bytes = crate::input::read_bytes(path, 16 << 20).map_err(|message| TableError {
        at: path.display().to_string(),
        message,
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(bytes.as_slice());
    let header = reader
        .headers()
        .map_err(|e| TableError {
            at: at(1),
            message: e.to_string(),
        })?
        .clone();
    let header: Vec<&str> = header.iter().collect();
    let ([cd, cf], []) =
        super::record::columns(&header, ["deflection", "force"], []).map_err(|message| {
            TableError {
                at: at(1),
                message: format!("{message} (deflection in m, force in N)"),
            }
        })?;
    let mut points = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| TableError {
            at: at(e.position().map_or(0, |p| p.line())),
            message: e.to_string(),
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let field = |c: usize, name: &str| -> Result<f64, TableError> {
            let text = record.get(c).unwrap_or("");
            text.parse::<f64>().map_err(|_| TableError {
                at: at(line),
                message: format!("{name} = {:?} is not a number", super::record::shown(text)),
            })
        };
        points.push([field(cd, "deflection")?, field(cf, "force")?]);
        if points.len() > MAX_TABLE_ROWS {
            return Err(TableError {
                at: at(line),
                message: format!("more than {MAX_TABLE_ROWS} rows"),
            });
        }
    }
    Ok(points)
}

impl BodyWall for ForceTable {
    fn implicit_lateral(&self, _dt: f64) -> ImplicitLateral {
        ImplicitLateral {
            stiffness: self
                .curve
                .as_ref()
                .map_or(0.0, |c| c.slope(self.last_deflection)),
            damping: self.damping,
            stiff_axis: None,
        }
    }
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let d = s.lateral_offset();
        let x = d.norm();
        let elastic = match (&self.curve, x > 0.0) {
            (Some(c), true) => -d / x * c.force(x),
            _ => Vector3::zeros(),
        };
        BodyWallWrench {
            force_world: elastic - s.lateral_velocity() * self.damping,
            torque_world: Vector3::zeros(),
        }
    }
    fn advance(&mut self, s: &ShaftState, _dt: f64) {
        self.last_deflection = s.lateral_offset().norm();
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        self.curve
            .as_ref()
            .map_or(0.0, |c| c.energy(s.lateral_offset().norm()))
    }
    fn reset(&mut self) {
        self.last_deflection = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Unit};
    use proptest::prelude::*;

    fn shaft(offset: Vector3<f64>) -> ShaftState {
        ShaftState {
            incision_world: Point3::origin(),
            incision_velocity_world: Vector3::zeros(),
            wrist_world: Point3::from(offset) + Vector3::new(0.0, 0.0, 0.2),
            dir_world: Unit::new_unchecked(-Vector3::z()),
            crossing_velocity_world: Vector3::zeros(),
            angular_velocity_world: Vector3::zeros(),
        }
    }

    #[test]
    fn a_linear_table_is_the_linear_wall_odd_and_extended_with_its_slope() {
        let t = ForceTable::from_points(vec![[0.001, 2.0], [0.002, 4.0], [0.004, 8.0]], 0.0)
            .expect("a table");
        let c = t.curve().expect("curve");
        // Joined to the origin; linear data reproduced exactly.
        for d in [0.0, 0.0005, 0.0013, 0.0031, 0.004] {
            assert!((c.force(d) - 2000.0 * d).abs() < 1e-12, "{d}");
            assert!((c.energy(d) - 1000.0 * d * d).abs() < 1e-15, "{d}");
        }
        // Beyond the last point: the end slope.
        assert!((c.force(0.01) - 20.0).abs() < 1e-9);
        assert!((c.slope(0.01) - 2000.0).abs() < 1e-9);
        // Odd: the force points back along the deflection, whatever its direction.
        let w = t.wrench(&shaft(Vector3::new(-0.0006, 0.0008, 0.0)), 1e-3);
        assert!((w.force_world - Vector3::new(1.2, -1.6, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn the_energy_is_the_integral_of_the_force() {
        let t = ForceTable::from_points(
            vec![
                [0.0, 0.0],
                [0.001, 0.5],
                [0.002, 1.6],
                [0.004, 6.0],
                [0.005, 10.0],
            ],
            0.0,
        )
        .expect("a table");
        let c = t.curve().expect("curve");
        let h = 1e-8;
        for d in [0.0003, 0.0015, 0.0027, 0.0049, 0.007] {
            let de = (c.energy(d + h) - c.energy(d - h)) / (2.0 * h);
            assert!(
                (de - c.force(d)).abs() < 1e-5 * c.force(d).max(1.0),
                "{d}: {de}"
            );
        }
    }

    #[test]
    fn bad_points_are_named_by_index() {
        let err = |points: Vec<[f64; 2]>| {
            ForceTable::from_points(points, 0.0)
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        let e = err(vec![[0.0, 0.0], [0.001, 2.0], [0.002, 1.0]]).expect_err("decreasing");
        assert!(
            e.contains("points[2]") && e.contains("must not decrease"),
            "{e}"
        );
        let e = err(vec![[0.0, 0.0], [0.002, 2.0], [0.002, 3.0]]).expect_err("repeated");
        assert!(
            e.contains("points[2]") && e.contains("must increase"),
            "{e}"
        );
        let e = err(vec![[0.0, 1.0], [0.002, 2.0]]).expect_err("offset");
        assert!(
            e.contains("points[0]") && e.contains("at zero deflection"),
            "{e}"
        );
        let e = err(vec![[0.0, 0.0], [f64::NAN, 2.0]]).expect_err("nan");
        assert!(e.contains("points[1]") && e.contains("not finite"), "{e}");
        let e = err(vec![[-0.001, 0.0], [0.001, 2.0]]).expect_err("negative");
        assert!(e.contains("points[0]"), "{e}");
        let e = err(vec![[0.0, 0.0]]).expect_err("one point");
        assert!(e.contains("fewer than 2"), "{e}");
        let e = err(vec![[0.0, 0.0], [2.0, 1.0]]).expect_err("2 m");
        assert!(e.contains("beyond 1 m"), "{e}");
    }

    proptest! {
        /// Shape preservation: between two points of a monotone table the curve stays between
        /// their forces and never decreases (no overshoot), whatever the spacing.
        #[test]
        fn a_monotone_table_gives_a_monotone_curve_without_overshoot(
            steps in proptest::collection::vec((1e-5f64..2e-3, 0.0f64..5.0), 2..12),
        ) {
            let mut points = vec![[0.0, 0.0]];
            for (dx, df) in &steps {
                let [x, f] = points[points.len() - 1];
                points.push([x + dx, f + df]);
            }
            let c = Curve::new(&points).expect("a monotone table");
            for w in points.windows(2) {
                let [x0, f0] = w[0];
                let [x1, f1] = w[1];
                let mut last = f0;
                for k in 0..=50 {
                    let d = x0 + (x1 - x0) * k as f64 / 50.0;
                    let f = c.force(d);
                    let slack = 1e-9 * f1.abs().max(1.0);
                    prop_assert!(f >= f0 - slack && f <= f1 + slack, "{f} outside [{f0}, {f1}]");
                    prop_assert!(f >= last - slack, "decreasing at {d}");
                    last = f;
                }
            }
        }
    }
}
