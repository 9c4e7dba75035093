//! Range types: numbers checked when they are parsed ("parse, don't validate"). A scene field of
//! type [`NonNegative`] cannot hold −1 or NaN: deserialising it fails, and the scene's error names
//! the field's dotted path (`sensors.wrist_noise_std_deg`), the value and the range, as every other
//! out-of-range value does (`SceneError::Invalid`). Code that builds a section in Rust makes its
//! numbers with `new` (checked, `Err` naming the range) or `of` (a constant, checked at compile
//! time). The predicate and the words of each range are written once, here; the body-wall models'
//! own checks use the same ones.
//!
//! Serde's errors carry text only, and inside an internally tagged enum (`[agent] kind = "live"`)
//! the path of a failing field is lost; [`located`] and [`tagged`] keep it, as a prefix
//! `` `field.path`: `` of the message that [`FieldError::decode`] reads back. [`parse_toml`] reads
//! any TOML text (a scene, a `[sweep]` file) that way, with the line of the failing key and
//! serde's words made plain (`1e300`, not its 301 digits; "a whole number", not `usize`). A leaf
//! module.

use serde::de::{DeserializeOwned, Error as _};
use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;

/// A number as an error message shows it: plain when short, in scientific notation when it
/// would print hundreds of digits.
pub fn number_text(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// The largest magnitude of any number in a scene or a record: no quantity here (m, s, N, N/m,
/// Hz, counts) comes near it, so a larger one is a typo or an attack, not a setting.
pub const MAX_MAGNITUDE: f64 = 1e9;

/// The longest simulated duration, s (about four months; [`SimDuration`]'s bound).
pub const MAX_DURATION: f64 = 1e7;

/// A value outside its type's range: the value as text and what it must be.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{value}{INVALID}{requirement}")]
pub struct OutOfRange {
    /// The value, as [`number_text`] shows it.
    pub value: String,
    /// What it must be (one of [`REQUIREMENTS`]).
    pub requirement: &'static str,
}

/// What joins a value and its requirement in an [`OutOfRange`] message.
const INVALID: &str = " is invalid: it must be ";

impl OutOfRange {
    /// Reads an [`OutOfRange`] back from its message (what serde kept of it).
    pub fn decode(message: &str) -> Option<Self> {
        let (value, requirement) = message.split_once(INVALID)?;
        let requirement = REQUIREMENTS.iter().find(|r| **r == requirement)?;
        Some(Self {
            value: value.to_owned(),
            requirement,
        })
    }
}

macro_rules! ranges {
    (
        floats { $($(#[$fdoc:meta])* $float:ident: $freq:literal, |$v:ident| $test:expr;)* }
        counts { $($(#[$cdoc:meta])* $count:ident: $lo:literal ..= $hi:literal, $creq:literal;)* }
    ) => {
        /// The words of every range of this module.
        pub const REQUIREMENTS: &[&str] = &[$($freq,)* $($creq,)*];

        $(
            $(#[$fdoc])*
            #[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
            #[serde(try_from = "f64", into = "f64")]
            pub struct $float(f64);

            impl $float {
                /// What a value of this type must be.
                pub const REQUIREMENT: &'static str = $freq;

                /// Whether `v` is in the range.
                pub const fn contains($v: f64) -> bool {
                    $test
                }

                /// `v`, if it is in the range.
                pub fn new(v: f64) -> Result<Self, OutOfRange> {
                    if Self::contains(v) {
                        Ok(Self(v))
                    } else {
                        Err(OutOfRange {
                            value: number_text(v),
                            requirement: $freq,
                        })
                    }
                }

                /// A constant in the range (out of range fails to compile in a `const`).
                pub const fn of(v: f64) -> Self {
                    assert!(Self::contains(v), concat!("a constant out of range: it must be ", $freq));
                    Self(v)
                }

                /// The number.
                pub const fn get(self) -> f64 {
                    self.0
                }
            }

            impl TryFrom<f64> for $float {
                type Error = OutOfRange;
                fn try_from(v: f64) -> Result<Self, OutOfRange> {
                    Self::new(v)
                }
            }

            impl From<$float> for f64 {
                fn from(v: $float) -> f64 {
                    v.0
                }
            }

            impl fmt::Display for $float {
                fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    self.0.fmt(f)
                }
            }
        )*

        $(
            $(#[$cdoc])*
            #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
            // Read as a number, so that 1e300 or 2.5 get this type's words (printed short),
            // not serde's type error with 300 digits.
            #[serde(try_from = "f64", into = "u64")]
            pub struct $count(usize);

            impl $count {
                /// What a value of this type must be.
                pub const REQUIREMENT: &'static str = $creq;
                /// The smallest value.
                pub const MIN: usize = $lo;
                /// The largest value.
                pub const MAX: usize = $hi;

                /// `n`, if it is in the range.
                pub fn new(n: i64) -> Result<Self, OutOfRange> {
                    match usize::try_from(n) {
                        Ok(u) if (Self::MIN..=Self::MAX).contains(&u) => Ok(Self(u)),
                        _ => Err(OutOfRange {
                            value: n.to_string(),
                            requirement: $creq,
                        }),
                    }
                }

                /// A constant in the range (out of range fails to compile in a `const`).
                pub const fn of(n: usize) -> Self {
                    assert!(n >= Self::MIN && n <= Self::MAX, concat!("a constant out of range: it must be ", $creq));
                    Self(n)
                }

                /// The count.
                pub const fn get(self) -> usize {
                    self.0
                }
            }

            impl TryFrom<f64> for $count {
                type Error = OutOfRange;
                fn try_from(v: f64) -> Result<Self, OutOfRange> {
                    if v.fract() == 0.0 && v >= Self::MIN as f64 && v <= Self::MAX as f64 {
                        Ok(Self(v as usize))
                    } else {
                        Err(OutOfRange {
                            value: number_text(v),
                            requirement: $creq,
                        })
                    }
                }
            }

            impl From<$count> for u64 {
                fn from(n: $count) -> u64 {
                    n.0 as u64
                }
            }

            impl fmt::Display for $count {
                fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    self.0.fmt(f)
                }
            }
        )*
    };
}

ranges! {
    floats {
        /// Finite and > 0 (a length, a limit).
        Positive: "finite and > 0", |v| v.is_finite() && v > 0.0;
        /// Finite and ≥ 0 (a stiffness, a damping, a noise level).
        NonNegative: "finite and ≥ 0", |v| v.is_finite() && v >= 0.0;
        /// A probability of an event that must not be certain: in [0, 1).
        Probability: "in [0, 1)", |v| v >= 0.0 && v < 1.0;
        /// The control period, s: in [1 µs, 0.1 s].
        TimeStep: "in [1e-6, 0.1] s", |v| v >= 1e-6 && v <= 0.1;
        /// A simulated duration, s: in (0, 1e7] (about 116 days).
        SimDuration: "in (0, 1e7] s", |v| v > 0.0 && v <= MAX_DURATION;
        /// A wall-clock timeout, s: in [1 ms, 1 h].
        Timeout: "in [0.001, 3600] s", |v| v >= 1e-3 && v <= 3600.0;
        /// A force limit, N: in [1 mN, 10 kN].
        ForceLimit: "in [0.001, 10000] N", |v| v >= 1e-3 && v <= 1e4;
    }
    counts {
        /// Physics substeps per control step: 1 to 1000.
        Substeps: 1 ..= 1000, "an integer in [1, 1000]";
    }
}

impl Default for NonNegative {
    /// Zero.
    fn default() -> Self {
        Self(0.0)
    }
}

impl Default for Probability {
    /// Zero: never.
    fn default() -> Self {
        Self(0.0)
    }
}

/// A field that could not be deserialised: its dotted path (`agent.stiffness`,
/// `robot.torque_limits[1]`; empty for the whole document) and serde's message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Dotted path of the field.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl FieldError {
    /// The field path and message of a path-tracked error: `outer` is where the tracker stopped,
    /// and a message prefixed `` `inner`: `` (made by [`located`] below a tagged enum) adds the
    /// rest of the path.
    pub fn decode(outer: &serde_path_to_error::Path, message: &str) -> Self {
        let mut field = path_text(outer);
        let mut message = message;
        while let Some((inner, rest)) = message.strip_prefix('`').and_then(|m| m.split_once("`: "))
        {
            if !inner.is_empty() {
                if !field.is_empty() && !inner.starts_with('[') {
                    field.push('.');
                }
                field.push_str(inner);
            }
            message = rest;
        }
        Self {
            field,
            message: plain_words(message),
        }
    }

    /// As errors print it: `field (line l): message` (each part where known).
    pub fn text(&self, line: Option<usize>) -> String {
        match (self.field.is_empty(), line) {
            (true, Some(l)) => format!("line {l}: {}", self.message),
            (false, Some(l)) => format!("{} (line {l}): {}", self.field, self.message),
            (false, None) => format!("{}: {}", self.field, self.message),
            (true, None) => self.message.clone(),
        }
    }

    /// The message with the path as its prefix, for a serde error of a containing deserialiser.
    fn encode(&self) -> String {
        format!("`{}`: {}", self.field, self.message)
    }
}

/// serde's type errors in a user's words: a quoted number short (`1e300`, not its 301 digits)
/// and an integer type said as such (`expected usize` is a whole number ≥ 0).
fn plain_words(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(open) = rest.find('`') {
        out.push_str(&rest[..=open]);
        rest = &rest[open + 1..];
        let Some(close) = rest.find('`') else {
            break;
        };
        let quoted = &rest[..close];
        match quoted.parse::<f64>() {
            Ok(v) if quoted.len() > 16 => out.push_str(&number_text(v)),
            _ => out.push_str(quoted),
        }
        out.push('`');
        rest = &rest[close + 1..];
    }
    out.push_str(rest);
    // toml's "integer `…` as i128" (a literal beyond 64 bits): the type is not the user's.
    let mut out = out.replace("` as i128", "`");
    for (rust, words) in [
        ("expected usize", "expected a whole number ≥ 0"),
        ("expected u64", "expected a whole number ≥ 0"),
        ("expected u32", "expected a whole number ≥ 0"),
        ("expected i64", "expected a whole number"),
        ("expected f64", "expected a number"),
    ] {
        if let Some(head) = out.strip_suffix(rust) {
            out = format!("{head}{words}");
            break;
        }
    }
    out
}

/// `a.b[2].c`, as a scene's errors write a field (enum variants are not part of it).
fn path_text(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut text = String::new();
    for segment in path {
        match segment {
            Segment::Seq { index } => text.push_str(&format!("[{index}]")),
            Segment::Map { key } => {
                if !text.is_empty() {
                    text.push('.');
                }
                text.push_str(key);
            }
            Segment::Enum { .. } => {}
            Segment::Unknown => {
                if !text.is_empty() {
                    text.push('.');
                }
                text.push('?');
            }
        }
    }
    text
}

/// TOML text that could not be read as the type asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TomlError {
    /// Not TOML (the parser's message names the line).
    Syntax(String),
    /// A field of the wrong type, unknown, missing or out of range: its path, and its line where
    /// it is written.
    Field {
        /// The field and serde's message (in plain words).
        error: FieldError,
        /// 1-based line of the key.
        line: Option<usize>,
    },
}

/// Deserialises `T` from TOML text (a scene, a `[sweep]` file), keeping the path of a failing
/// field and the line of its key.
pub fn parse_toml<T: DeserializeOwned>(text: &str) -> Result<T, TomlError> {
    let document = toml::Deserializer::parse(text).map_err(|e| TomlError::Syntax(e.to_string()))?;
    serde_path_to_error::deserialize(document).map_err(|e| {
        let line = e.inner().span().map(|s| {
            // Bytes, not a slice of the text: a span is never trusted to fall on a char.
            let before = &text.as_bytes()[..s.start.min(text.len())];
            before.iter().filter(|&&b| b == b'\n').count() + 1
        });
        let error = FieldError::decode(e.path(), e.inner().message());
        // Below an internally tagged table (`[agent]`) serde's span is the whole table's:
        // the line of the key itself, where it is found inside that table.
        let line = line.map(|l| key_line(text, l, &error.field).unwrap_or(l));
        TomlError::Field { error, line }
    })
}

/// The line of `field`'s last key: inside the key's own table where it is written with a header
/// (`[agent.subject]`, `[[estimators.dong]]`) at or after line `from` (1-based), else inside the
/// table that starts at `from`; the first line from there, before the next table header, where
/// the key is assigned (`key =`, also inside an inline table). `None` where it is not written (a
/// missing field).
fn key_line(text: &str, from: usize, field: &str) -> Option<usize> {
    let names: Vec<&str> = field
        .split('.')
        .map(|s| s.split('[').next().unwrap_or(s))
        .collect();
    let (key, parents) = names.split_last()?;
    if key.is_empty() {
        return None;
    }
    let parent = parents.join(".");
    let header = |line: &str| -> Option<String> {
        let t = line.trim();
        let name = match t.strip_prefix("[[") {
            Some(rest) => rest.split("]]").next(),
            None => t.strip_prefix('[').and_then(|rest| rest.split(']').next()),
        };
        name.map(|n| n.chars().filter(|c| !c.is_whitespace()).collect())
    };
    let lines: Vec<&str> = text.lines().collect();
    let start = (from.saturating_sub(1)..lines.len())
        .find(|&k| header(lines[k]).is_some_and(|h| h == parent))
        .map_or(from, |k| k + 1);
    let assigns = |line: &str| {
        line.match_indices(key).any(|(at, _)| {
            let before = line[..at].chars().next_back();
            let after = line[at + key.len()..].trim_start();
            before.is_none_or(|c| c == '{' || c == ',' || c.is_whitespace())
                && after.starts_with('=')
        })
    };
    lines
        .iter()
        .enumerate()
        .skip(start.saturating_sub(1))
        .take_while(|(k, line)| *k + 1 == start || !line.trim_start().starts_with('['))
        .find(|(_, line)| assigns(line.split('#').next().unwrap_or("")))
        .map(|(k, _)| k + 1)
}

/// Deserialises `T` from a TOML value, keeping the path of a failing field.
pub fn located<T: DeserializeOwned>(value: toml::Value) -> Result<T, FieldError> {
    serde_path_to_error::deserialize(value)
        .map_err(|e| FieldError::decode(e.path(), e.inner().message()))
}

/// Deserialises an internally tagged enum (`kind = "…"` beside the variant's fields) with the
/// path of a failing field kept: reads the table, takes out `tag`, and hands the rest to
/// `variant` with the tag's value, which deserialises the variant's own struct with [`located`].
/// `kinds` are the tag's values, for the message of an unknown one.
pub fn tagged<'de, D, T>(
    deserializer: D,
    tag: &'static str,
    kinds: &'static [&'static str],
    variant: impl FnOnce(&str, toml::Value) -> Option<Result<T, FieldError>>,
) -> Result<T, D::Error>
where
    D: Deserializer<'de>,
{
    let mut table = toml::Table::deserialize(deserializer)?;
    let kind = match table.remove(tag) {
        Some(toml::Value::String(kind)) => kind,
        Some(other) => {
            return Err(D::Error::custom(format!(
                "`{tag}`: invalid type: {}, expected a string",
                other.type_str()
            )));
        }
        None => return Err(D::Error::missing_field(tag)),
    };
    match variant(&kind, toml::Value::Table(table)) {
        Some(result) => result.map_err(|e| D::Error::custom(e.encode())),
        None => Err(D::Error::custom(format!(
            "`{tag}`: unknown variant `{kind}`, expected one of {}",
            kinds
                .iter()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn each_range_takes_its_values_and_refuses_the_rest_with_its_words() {
        assert_eq!(Positive::new(0.5).map(Positive::get), Ok(0.5));
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = Positive::new(v).expect_err("outside");
            assert_eq!(e.requirement, "finite and > 0");
        }
        assert!(NonNegative::new(0.0).is_ok());
        assert!(NonNegative::new(-0.0).is_ok());
        assert!(NonNegative::new(-1e-300).is_err());
        assert!(Probability::new(0.0).is_ok());
        assert!(Probability::new(1.0).is_err());
        assert!(TimeStep::new(1e-3).is_ok());
        assert!(TimeStep::new(0.2).is_err());
        // Its words are its predicate: (0, 1e7].
        assert!(SimDuration::new(1e-12).is_ok() && SimDuration::new(MAX_DURATION).is_ok());
        assert!(SimDuration::new(0.0).is_err() && SimDuration::new(MAX_DURATION * 1.0001).is_err());
        assert!(Substeps::new(1000).is_ok());
        assert_eq!(
            Substeps::new(0).expect_err("0").to_string(),
            "0 is invalid: it must be an integer in [1, 1000]"
        );
        assert_eq!(
            Substeps::try_from(1e300).expect_err("1e300").to_string(),
            "1e300 is invalid: it must be an integer in [1, 1000]"
        );
        assert!(Substeps::try_from(2.5).is_err());
        assert_eq!(Substeps::try_from(4.0).map(Substeps::get), Ok(4));
        assert!(Substeps::new(-3).is_err());
        assert!(Substeps::new(i64::MAX).is_err());
        // Numbers print short: 1e300, not 301 digits.
        assert_eq!(
            Positive::new(-1e300).expect_err("negative").to_string(),
            "-1e300 is invalid: it must be finite and > 0"
        );
    }

    #[test]
    fn serde_type_errors_print_numbers_short_and_types_in_words() {
        #[derive(Debug, Deserialize)]
        struct T {
            #[allow(dead_code)]
            n: usize,
        }
        let e = located::<T>(toml::Value::Table(
            [("n".to_owned(), toml::Value::Float(1e300))]
                .into_iter()
                .collect(),
        ))
        .expect_err("a float");
        assert_eq!(e.field, "n");
        assert_eq!(
            e.message,
            "invalid type: floating point `1e300`, expected a whole number ≥ 0"
        );
        // Short numbers and other quotes are left as they are.
        assert_eq!(plain_words("`2.5` and `agent`"), "`2.5` and `agent`");
        assert_eq!(plain_words("an open ` quote"), "an open ` quote");
        assert_eq!(
            plain_words("invalid type: integer `99999999999999999999999` as i128, expected u64"),
            "invalid type: integer `1e23`, expected a whole number ≥ 0"
        );
    }

    #[test]
    fn constants_are_checked_and_keep_their_value() {
        const DT: TimeStep = TimeStep::of(1e-3);
        assert_eq!(DT.get(), 1e-3);
        assert_eq!(Substeps::of(4).get(), 4);
    }

    proptest! {
        /// Every message decodes back to the value and the same static requirement.
        #[test]
        fn messages_decode_to_what_made_them(v in proptest::num::f64::ANY) {
            for e in [Positive::new(v).err(), NonNegative::new(v).err(), Probability::new(v).err(),
                      TimeStep::new(v).err(), SimDuration::new(v).err(), Timeout::new(v).err(),
                      ForceLimit::new(v).err()].into_iter().flatten() {
                prop_assert_eq!(OutOfRange::decode(&e.to_string()), Some(e));
            }
        }

        /// Serialising and deserialising a ranged number gives it back bit for bit.
        #[test]
        fn ranged_numbers_round_trip_through_toml(v in 1e-9f64..1e6) {
            #[derive(Serialize, Deserialize)]
            struct T { x: Positive }
            let text = toml::to_string(&T { x: Positive::new(v).expect("positive") }).expect("to toml");
            let back: T = toml::from_str(&text).expect("from toml");
            prop_assert_eq!(back.x.get().to_bits(), v.to_bits());
        }
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        stiffness: NonNegative,
        #[serde(default)]
        limits: Vec<Positive>,
    }

    #[derive(Debug)]
    enum Tagged {
        A(Inner),
    }

    impl<'de> Deserialize<'de> for Tagged {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            tagged(d, "kind", &["a"], |kind, rest| match kind {
                "a" => Some(located(rest).map(Tagged::A)),
                _ => None,
            })
        }
    }

    #[derive(Debug, Deserialize)]
    struct Outer {
        #[allow(dead_code)]
        part: Tagged,
    }

    fn error_of(text: &str) -> FieldError {
        let de = toml::Deserializer::parse(text).expect("toml");
        let e = serde_path_to_error::deserialize::<_, Outer>(de).expect_err("invalid");
        FieldError::decode(e.path(), e.inner().message())
    }

    #[test]
    fn a_field_below_a_tagged_enum_keeps_its_path() {
        let e = error_of("[part]\nkind = 'a'\nstiffness = -1\n");
        assert_eq!(e.field, "part.stiffness");
        assert_eq!(
            OutOfRange::decode(&e.message).map(|r| r.requirement),
            Some("finite and ≥ 0")
        );
        let e = error_of("part = { kind = 'a', stiffness = 1, limits = [1, 0] }");
        assert_eq!(e.field, "part.limits[1]");
        let e = error_of("[part]\nkind = 'b'\nstiffness = 1\n");
        assert_eq!(e.field, "part.kind");
        assert!(e.message.contains("unknown variant `b`"), "{e:?}");
        let e = error_of("[part]\nstiffness = 1\n");
        assert!(e.message.contains("missing field `kind`"), "{e:?}");
        let e = error_of("[part]\nkind = 'a'\nstiffness = 1\nstifness = 2\n");
        assert_eq!(e.field, "part.stifness");
        assert!(e.message.contains("unknown field"), "{e:?}");
        let t: Outer = toml::from_str("[part]\nkind = 'a'\nstiffness = 1\n").expect("valid");
        let Tagged::A(inner) = t.part;
        assert_eq!(inner.stiffness.get(), 1.0);
        assert!(inner.limits.is_empty());
    }
}
