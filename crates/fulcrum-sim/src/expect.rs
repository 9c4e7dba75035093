//! `[[expect]]`: what a scene is for, as checks on its run's numbers. A CI job runs the scene
//! (`fulcrum run`, `fulcrum test`) and the verdict is these checks, not "it did not crash".
//!
//! ```toml
//! [[expect]]                      # the EKF's mean fulcrum error, after convergence, below 0.5 mm
//! quantity = "fulcrum_error"      # as in the summary (`fulcrum_error_m` is the same quantity)
//! estimator = "ekf"
//! statistic = "mean"              # mean (default), rms, max, final
//! below = 0.0005                  # SI: m
//!
//! [[expect]]                      # the paper's claim: the EKF below Dong's by a factor
//! quantity = "fulcrum_error"
//! estimator = "ekf"
//! relative_to = "dong20"          # the bounds are on the ratio ekf / dong20
//! below = 0.5
//! after = 5.0                     # the window: steps with t > 5 s (default: the summary's)
//! ```
//!
//! This module is the schema and its checks (validated with the scene: an unknown quantity or
//! estimator is an error naming the field and the value); `fulcrum-experiments` evaluates it.

use serde::{Deserialize, Serialize};

/// One `[[expect]]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expectation {
    /// A name for reports and baselines (default: generated from the fields, e.g. `mean
    /// fulcrum_error_m of ekf`). Names are unique within a scene.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The quantity, as in the summary ([`Quantity::NAMES`]; the unit suffix may be left out).
    pub quantity: String,
    /// The estimator (fulcrum estimates) or tip label (tip estimates): needed for
    /// `fulcrum_error` and `tip_error`, refused for the world's own quantities.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator: Option<String>,
    /// What of the window's values is checked (default: `mean`).
    #[serde(default)]
    pub statistic: Statistic,
    /// The window starts after this time, s (default: the summary's window — the second half of
    /// the run, or the hand's task).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub after: Option<f64>,
    /// The window ends at this time, s (default: the end of the run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub before: Option<f64>,
    /// The value must be below this (strictly), in the quantity's SI unit (or a ratio with
    /// `relative_to`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below: Option<f64>,
    /// The value must be above this (strictly).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub above: Option<f64>,
    /// Another estimator of the same quantity: the bounds are then on the ratio `value of
    /// estimator / value of relative_to` over the same window and statistic.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_to: Option<String>,
}

/// The statistic of an expectation over its window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Statistic {
    /// Mean.
    #[default]
    Mean,
    /// Root mean square.
    Rms,
    /// Largest value.
    Max,
    /// The last value in the window.
    Final,
}

impl Statistic {
    /// As written in TOML.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mean => "mean",
            Self::Rms => "rms",
            Self::Max => "max",
            Self::Final => "final",
        }
    }
}

/// Which estimates a per-estimator quantity is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimateKind {
    /// A fulcrum estimate (labels of the estimator bank's fulcrum outputs).
    Fulcrum,
    /// A tip estimate (`raw`, `filtered` and the fulcrum labels).
    Tip,
    /// A `[[fixtures]]` table (its `name`).
    Fixture,
}

/// A quantity an expectation can check: the summary's, plus the run's own scalars.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Quantity {
    /// Distance of a fulcrum estimate from the true incision, m.
    FulcrumError,
    /// Distance of a tip estimate from the true tip, m.
    TipError,
    /// Magnitude of the body wall's force on the instrument, N.
    BodyWallForce,
    /// Lateral deflection of the body wall, m.
    BodyWallDeflection,
    /// Distance of the wrist from the controller's target, m.
    WristTrackingError,
    /// Signed penetration of the true tip into the virtual wall (positive inside), m.
    WallPenetrationTrue,
    /// Signed penetration of the rendered tip estimate, m.
    WallPenetrationEstimated,
    /// Magnitude of the hand's force, N.
    HandForce,
    /// Distance the true tip slid over the wall before the hand let go (or the run ended), m.
    StopDistance,
    /// When the hand let go, s (the end of the run if it did not).
    StopTime,
    /// Samples lost or skipped by the estimators over the whole run.
    InvalidSamples,
    /// Signed penetration of the true tip into a fixture (positive inside), m.
    FixturePenetrationTrue,
    /// Signed penetration of the tip estimate the fixture is rendered at, m.
    FixturePenetrationEstimated,
    /// Magnitude of a fixture's contact force on the true instrument (`[fixtures.collider]`), N.
    FixtureContactForce,
}

/// Where a quantity's values come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// One value per step, for one estimate.
    Estimate(EstimateKind),
    /// One value per step, of the world.
    World,
    /// One value per run: statistics and windows do not apply.
    Run,
}

/// What a scene must have for a quantity to have values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Needs {
    /// Nothing.
    Nothing,
    /// A `[virtual_wall]`.
    VirtualWall,
    /// An `[agent]`.
    Hand,
    /// A `controller.target`.
    Target,
}

impl Quantity {
    /// Every quantity.
    pub const ALL: [Quantity; 14] = [
        Self::FulcrumError,
        Self::TipError,
        Self::BodyWallForce,
        Self::BodyWallDeflection,
        Self::WristTrackingError,
        Self::WallPenetrationTrue,
        Self::WallPenetrationEstimated,
        Self::HandForce,
        Self::StopDistance,
        Self::StopTime,
        Self::InvalidSamples,
        Self::FixturePenetrationTrue,
        Self::FixturePenetrationEstimated,
        Self::FixtureContactForce,
    ];

    /// The names, as in the summary and the sweep CSVs (with the unit).
    pub const NAMES: [&'static str; 14] = [
        "fulcrum_error_m",
        "tip_error_m",
        "body_wall_force_n",
        "body_wall_deflection_m",
        "wrist_tracking_error_m",
        "wall_penetration_true_m",
        "wall_penetration_estimated_m",
        "hand_force_n",
        "stop_distance_m",
        "stop_time_s",
        "invalid_samples",
        "fixture_penetration_true_m",
        "fixture_penetration_estimated_m",
        "fixture_contact_force_n",
    ];

    /// The name, as in the summary (with its unit suffix).
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// `name` with or without its unit suffix (`fulcrum_error`, `fulcrum_error_m`).
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|q| {
            let full = q.name();
            full == name || full.strip_suffix(q.unit_suffix()) == Some(name)
        })
    }

    fn unit_suffix(self) -> &'static str {
        match self.unit() {
            "m" => "_m",
            "N" => "_n",
            "s" => "_s",
            _ => "",
        }
    }

    /// The SI unit (`""` for a count).
    pub fn unit(self) -> &'static str {
        match self {
            Self::BodyWallForce | Self::HandForce | Self::FixtureContactForce => "N",
            Self::StopTime => "s",
            Self::InvalidSamples => "",
            _ => "m",
        }
    }

    /// Where its values come from.
    pub fn source(self) -> Source {
        match self {
            Self::FulcrumError => Source::Estimate(EstimateKind::Fulcrum),
            Self::TipError => Source::Estimate(EstimateKind::Tip),
            Self::FixturePenetrationTrue
            | Self::FixturePenetrationEstimated
            | Self::FixtureContactForce => Source::Estimate(EstimateKind::Fixture),
            Self::StopDistance | Self::StopTime | Self::InvalidSamples => Source::Run,
            _ => Source::World,
        }
    }

    /// What the scene needs for it to have values.
    pub fn needs(self) -> Needs {
        match self {
            Self::WallPenetrationTrue | Self::WallPenetrationEstimated => Needs::VirtualWall,
            Self::HandForce | Self::StopDistance | Self::StopTime => Needs::Hand,
            Self::WristTrackingError => Needs::Target,
            _ => Needs::Nothing,
        }
    }

    /// Is a lower value better (errors, forces, penetration)? (`false`: the slide distance.)
    pub fn lower_is_better(self) -> bool {
        !matches!(self, Self::StopDistance)
    }
}

/// An expectation that cannot be checked: its field, the value and what it must be.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectationError {
    /// The field within the table (`quantity`, `estimator`, …).
    pub field: &'static str,
    /// The value as written.
    pub value: String,
    /// What it must be.
    pub requirement: String,
}

/// What a scene offers its expectations: its estimate labels and parts.
#[derive(Debug, Clone, PartialEq)]
pub struct Offer {
    /// Labels of the fulcrum estimates.
    pub fulcrum_labels: Vec<String>,
    /// Labels of the tip estimates.
    pub tip_labels: Vec<String>,
    /// Names of the `[[fixtures]]`.
    pub fixture_names: Vec<String>,
    /// Has a `[virtual_wall]`.
    pub virtual_wall: bool,
    /// Has an `[agent]`.
    pub hand: bool,
    /// Has a `controller.target`.
    pub target: bool,
    /// The run's duration, s (a window must start before it ends).
    pub duration: f64,
}

/// The longest expectation name, bytes.
pub const MAX_NAME_LEN: usize = 200;
/// The most expectations in one scene.
pub const MAX_EXPECTATIONS: usize = 1000;

impl Expectation {
    /// The quantity (after [`Expectation::validate`], always `Some`).
    pub fn parsed_quantity(&self) -> Option<Quantity> {
        Quantity::parse(&self.quantity)
    }

    /// The name in reports and baselines: `name`, or generated from the fields
    /// (`mean fulcrum_error_m of ekf / dong20 after 5 s`).
    pub fn id(&self) -> String {
        if let Some(n) = &self.name {
            return n.clone();
        }
        let quantity = match self.parsed_quantity() {
            Some(q) => q.name(),
            None => self.quantity.as_str(),
        };
        let run_scalar = self.parsed_quantity().map(Quantity::source) == Some(Source::Run);
        let mut s = if run_scalar {
            quantity.to_string()
        } else {
            format!("{} {quantity}", self.statistic.name())
        };
        if let Some(e) = &self.estimator {
            s.push_str(&format!(" of {e}"));
        }
        if let Some(r) = &self.relative_to {
            s.push_str(&format!(" / {r}"));
        }
        if let Some(a) = self.after {
            s.push_str(&format!(" after {a} s"));
        }
        if let Some(b) = self.before {
            s.push_str(&format!(" before {b} s"));
        }
        s
    }

    /// Checks the table against what the scene offers.
    pub fn validate(&self, offer: &Offer) -> Result<Quantity, ExpectationError> {
        self.check_name()?;
        let quantity = Quantity::parse(&self.quantity).ok_or_else(|| {
            err(
                "quantity",
                format!("{:?}", self.quantity),
                format!("one of {}", Quantity::NAMES.join(", ")),
            )
        })?;
        self.check_sources(quantity, offer)?;
        if quantity.source() == Source::Run {
            self.check_run_scalar(quantity)?;
        }
        self.check_needs(quantity, offer)?;
        self.check_window(offer)?;
        self.check_bounds()?;
        if self.relative_to.is_some() && self.relative_to == self.estimator {
            return Err(err(
                "relative_to",
                format!("{:?}", self.relative_to.as_deref().unwrap_or_default()),
                "another estimator than `estimator` (the ratio would be 1)".into(),
            ));
        }
        Ok(quantity)
    }

    /// `name`, if set: a non-empty line of at most [`MAX_NAME_LEN`] bytes.
    fn check_name(&self) -> Result<(), ExpectationError> {
        if let Some(n) = &self.name
            && (n.trim().is_empty() || n.len() > MAX_NAME_LEN || n.contains(['\n', '\r', '\0']))
        {
            // A long name is shown cut: the message stays readable.
            let shown = if n.len() > 60 {
                let cut: String = n.chars().take(40).collect();
                format!("{cut:?}… ({} bytes)", n.len())
            } else {
                format!("{n:?}")
            };
            return Err(err(
                "name",
                shown,
                format!("a non-empty line of at most {MAX_NAME_LEN} bytes"),
            ));
        }
        Ok(())
    }

    /// `estimator` and `relative_to`: labels the scene offers for a per-estimate quantity, left
    /// out for the world's own.
    fn check_sources(&self, quantity: Quantity, offer: &Offer) -> Result<(), ExpectationError> {
        match quantity.source() {
            Source::Estimate(kind) => {
                let (known, what) = match kind {
                    EstimateKind::Fulcrum => (&offer.fulcrum_labels, "fulcrum estimates"),
                    EstimateKind::Tip => (&offer.tip_labels, "tip estimates"),
                    EstimateKind::Fixture => (&offer.fixture_names, "fixtures"),
                };
                let check = |field: &'static str, label: &Option<String>| match label {
                    None => Err(err(
                        field,
                        "missing".into(),
                        format!(
                            "set for {}: one of this scene's {what}: {}",
                            quantity.name(),
                            known.join(", ")
                        ),
                    )),
                    Some(l) if !known.contains(l) => Err(err(
                        field,
                        format!("{l:?}"),
                        format!("one of this scene's {what}: {}", known.join(", ")),
                    )),
                    Some(_) => Ok(()),
                };
                check("estimator", &self.estimator)?;
                if self.relative_to.is_some() {
                    check("relative_to", &self.relative_to)?;
                }
            }
            Source::World | Source::Run => {
                for (field, v) in [
                    ("estimator", &self.estimator),
                    ("relative_to", &self.relative_to),
                ] {
                    if let Some(v) = v {
                        return Err(err(
                            field,
                            format!("{v:?}"),
                            format!(
                                "left out: {} is the world's, not an estimator's",
                                quantity.name()
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// A run's scalar takes no window and no statistic.
    fn check_run_scalar(&self, quantity: Quantity) -> Result<(), ExpectationError> {
        for (field, v) in [("after", self.after), ("before", self.before)] {
            if let Some(v) = v {
                return Err(err(
                    field,
                    v.to_string(),
                    format!("left out: {} is one value per run", quantity.name()),
                ));
            }
        }
        if self.statistic != Statistic::Mean {
            return Err(err(
                "statistic",
                format!("{:?}", self.statistic.name()),
                format!("left out: {} is one value per run", quantity.name()),
            ));
        }
        Ok(())
    }

    /// The scene has the part the quantity needs.
    fn check_needs(&self, quantity: Quantity, offer: &Offer) -> Result<(), ExpectationError> {
        let (has, part) = match quantity.needs() {
            Needs::Nothing => (true, ""),
            Needs::VirtualWall => (offer.virtual_wall, "a [virtual_wall]"),
            Needs::Hand => (offer.hand, "an [agent] (a hand)"),
            Needs::Target => (offer.target, "a controller.target"),
        };
        if !has {
            return Err(err(
                "quantity",
                format!("{:?}", self.quantity),
                format!("a quantity of this scene: {} needs {part}", quantity.name()),
            ));
        }
        Ok(())
    }

    /// `after` and `before`: finite, ≥ 0, in order, and the window starts before the run ends.
    fn check_window(&self, offer: &Offer) -> Result<(), ExpectationError> {
        for (field, v) in [("after", self.after), ("before", self.before)] {
            if let Some(v) = v
                && !(v.is_finite() && v >= 0.0)
            {
                return Err(err(field, v.to_string(), "finite and ≥ 0 s".into()));
            }
        }
        if let Some(a) = self.after
            && !(a < offer.duration)
        {
            return Err(err(
                "after",
                a.to_string(),
                format!(
                    "before the end of the run (duration = {} s): the window would hold no step",
                    offer.duration
                ),
            ));
        }
        if let (Some(a), Some(b)) = (self.after, self.before)
            && !(a < b)
        {
            return Err(err(
                "before",
                b.to_string(),
                format!("later than after = {a} s"),
            ));
        }
        Ok(())
    }

    /// `below` and `above`: finite, and some value could pass.
    fn check_bounds(&self) -> Result<(), ExpectationError> {
        for (field, v) in [("below", self.below), ("above", self.above)] {
            if let Some(v) = v
                && !v.is_finite()
            {
                return Err(err(field, v.to_string(), "finite".into()));
            }
        }
        if let (Some(a), Some(b)) = (self.above, self.below)
            && !(a < b)
        {
            return Err(err(
                "below",
                b.to_string(),
                format!("greater than above = {a} (no value could pass)"),
            ));
        }
        Ok(())
    }
}

/// An [`ExpectationError`] from its parts.
fn err(field: &'static str, value: String, requirement: String) -> ExpectationError {
    ExpectationError {
        field,
        value,
        requirement,
    }
}

/// The window of steps a per-step expectation summarises.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Window {
    /// The summary's window.
    Summary,
    /// `after < t ≤ before`.
    Times {
        /// s (0: from the start).
        after: f64,
        /// s (infinite: to the end).
        before: f64,
    },
}

impl Expectation {
    /// Its window.
    pub fn window(&self) -> Window {
        match (self.after, self.before) {
            (None, None) => Window::Summary,
            (a, b) => Window::Times {
                after: a.unwrap_or(f64::NEG_INFINITY),
                before: b.unwrap_or(f64::INFINITY),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn offer() -> Offer {
        Offer {
            fulcrum_labels: vec!["ekf".into(), "dong20".into()],
            tip_labels: vec!["raw".into(), "filtered".into(), "ekf".into()],
            fixture_names: vec!["liver".into()],
            virtual_wall: false,
            hand: false,
            target: true,
            duration: 10.0,
        }
    }

    fn parse(text: &str) -> Expectation {
        toml::from_str(text).expect("an expectation table")
    }

    #[test]
    fn quantities_parse_with_or_without_their_unit() {
        for q in Quantity::ALL {
            assert_eq!(Quantity::parse(q.name()), Some(q));
        }
        assert_eq!(
            Quantity::parse("fulcrum_error"),
            Some(Quantity::FulcrumError)
        );
        assert_eq!(Quantity::parse("stop_time"), Some(Quantity::StopTime));
        assert_eq!(
            Quantity::parse("body_wall_force"),
            Some(Quantity::BodyWallForce)
        );
        assert_eq!(Quantity::parse("fulcrum_err"), None);
        assert_eq!(Quantity::parse("fulcrum_error_n"), None);
    }

    #[test]
    fn a_valid_expectation_and_its_generated_name() {
        let e = parse(
            "quantity = 'fulcrum_error'\nestimator = 'ekf'\nrelative_to = 'dong20'\nbelow = 0.5\nafter = 5.0",
        );
        assert_eq!(e.validate(&offer()), Ok(Quantity::FulcrumError));
        assert_eq!(e.id(), "mean fulcrum_error_m of ekf / dong20 after 5 s");
        assert_eq!(
            e.window(),
            Window::Times {
                after: 5.0,
                before: f64::INFINITY
            }
        );
    }

    #[test]
    fn every_mistake_names_its_field_and_value() {
        let cases = [
            (
                "quantity = 'fulcrum_eror'\nestimator = 'ekf'",
                "quantity",
                "\"fulcrum_eror\"",
            ),
            ("quantity = 'fulcrum_error'", "estimator", "missing"),
            (
                "quantity = 'fulcrum_error'\nestimator = 'raw'",
                "estimator",
                "\"raw\"",
            ),
            (
                "quantity = 'tip_error'\nestimator = 'dong20'",
                "estimator",
                "\"dong20\"",
            ),
            (
                "quantity = 'tip_error'\nestimator = 'ekf'\nrelative_to = 'dong'",
                "relative_to",
                "\"dong\"",
            ),
            (
                "quantity = 'tip_error'\nestimator = 'ekf'\nrelative_to = 'ekf'",
                "relative_to",
                "\"ekf\"",
            ),
            (
                "quantity = 'body_wall_force'\nestimator = 'ekf'",
                "estimator",
                "\"ekf\"",
            ),
            (
                "quantity = 'stop_distance'",
                "quantity",
                "\"stop_distance\"",
            ),
            (
                "quantity = 'wall_penetration_true'",
                "quantity",
                "\"wall_penetration_true\"",
            ),
            ("quantity = 'invalid_samples'\nafter = 1.0", "after", "1"),
            (
                "quantity = 'invalid_samples'\nstatistic = 'max'",
                "statistic",
                "\"max\"",
            ),
            ("quantity = 'body_wall_force'\nafter = -1.0", "after", "-1"),
            (
                "quantity = 'body_wall_force'\nafter = 2.0\nbefore = 1.0",
                "before",
                "1",
            ),
            (
                "quantity = 'body_wall_force'\nabove = 2.0\nbelow = 1.0",
                "below",
                "1",
            ),
            ("quantity = 'body_wall_force'\nbelow = nan", "below", "NaN"),
            ("quantity = 'body_wall_force'\nname = ' '", "name", "\" \""),
        ];
        for (text, field, value) in cases {
            let e = parse(text);
            let got = e.validate(&offer()).expect_err(text);
            assert_eq!((got.field, got.value.as_str()), (field, value), "{text}");
            assert!(!got.requirement.is_empty());
        }
    }

    #[test]
    fn a_long_name_is_refused_and_shown_cut() {
        let e = Expectation {
            name: Some("a".repeat(300)),
            ..parse("quantity = 'body_wall_force'")
        };
        let got = e.validate(&offer()).expect_err("too long");
        assert_eq!(got.field, "name");
        assert!(got.value.ends_with("… (300 bytes)"), "{}", got.value);
        assert!(got.value.len() < 60, "{}", got.value);
    }

    #[test]
    fn unknown_fields_and_statistics_are_parse_errors() {
        assert!(toml::from_str::<Expectation>("quantity = 'x'\nbelwo = 1.0").is_err());
        assert!(toml::from_str::<Expectation>("quantity = 'x'\nstatistic = 'median'").is_err());
    }
}
