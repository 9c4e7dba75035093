//! Setting scene values by dotted path: what `fulcrum sweep --set` and the Python `Scene.set`
//! share. A path names a value as written in the scene TOML (`body_wall.lateral.stiffness`,
//! `sensors.wrist_noise_std_deg`, array elements by index: `estimators.dong.0.buffer_len`); the
//! value must have the type the scene already holds there (an integer widens to a float), and
//! the changed scene is validated whole, so an override is refused with the same message as the
//! same value written in the file.

use crate::scene::{CompiledScene, Scene, SceneError};
use std::path::Path;

pub use crate::error::OverrideError;

/// Parses one value as written on a command line: an integer, a float, `true`/`false`, or text
/// (optionally in double quotes).
pub fn parse_value(text: &str) -> toml::Value {
    if let Ok(i) = text.parse::<i64>() {
        return toml::Value::Integer(i);
    }
    if let Ok(f) = text.parse::<f64>() {
        return toml::Value::Float(f);
    }
    match text {
        "true" => return toml::Value::Boolean(true),
        "false" => return toml::Value::Boolean(false),
        _ => {}
    }
    let unquoted = text
        .strip_prefix('"')
        .and_then(|t| t.strip_suffix('"'))
        .unwrap_or(text);
    toml::Value::String(unquoted.to_owned())
}

/// Text of a value as written in a CSV (numbers in their shortest exact form).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => ryu::Buffer::new().format(*f).to_owned(),
        other => other.to_string(),
    }
}

/// The most values of one `PATH=V1,V2,…` assignment (a sweep's grid is bounded separately).
pub const MAX_VALUES: usize = 1_000_000;

/// Parses `PATH=V1[,V2…]` (`fulcrum sweep --set`): the dotted path and its values, each as
/// [`parse_value`] reads it. The path's existence and the values' types are checked when they
/// are set ([`Scene::with_values`]).
pub fn parse_assignment(arg: &str) -> Result<(String, Vec<toml::Value>), OverrideError> {
    let shown = || arg.chars().take(80).collect::<String>();
    let Some((path, values)) = arg.split_once('=') else {
        return Err(OverrideError {
            field: "--set".into(),
            value: shown(),
            requirement: "PATH=VALUE[,VALUE…], e.g. body_wall.lateral.stiffness=500,1000".into(),
            wrong_type: false,
        });
    };
    let path = path.trim();
    if path.is_empty() || values.trim().is_empty() {
        return Err(OverrideError {
            field: "--set".into(),
            value: shown(),
            requirement: "a path and at least one value".into(),
            wrong_type: false,
        });
    }
    let count = values.split(',').count();
    if count > MAX_VALUES {
        return Err(OverrideError {
            field: "--set".into(),
            value: format!(
                "{} with {count} values",
                path.chars().take(80).collect::<String>()
            ),
            requirement: "at most 1000000 values per parameter".into(),
            wrong_type: false,
        });
    }
    let values = values.split(',').map(|v| parse_value(v.trim())).collect();
    Ok((path.to_owned(), values))
}

/// The most parts of a dotted path (no scene is nested deeper than a few levels).
pub const MAX_PATH_PARTS: usize = 16;

/// Sets the value at dotted `path` in a scene's TOML tree, keeping its type.
pub fn set_path(
    root: &mut toml::Value,
    path: &str,
    value: &toml::Value,
) -> Result<(), OverrideError> {
    // The whole path as written, and where it stops existing with what is there instead.
    let not_found = |walked: &str, there: Option<&toml::Table>| OverrideError {
        // (A path is text from the command line: at most 200 characters of it are shown.)
        field: path.chars().take(200).collect(),
        value: value_text(value),
        requirement: format!(
            "a path that exists in the scene (optional sections must be written in the scene to be set): there is no `{}`{}",
            walked.chars().take(200).collect::<String>(),
            there.map_or(String::new(), |t| format!(
                " (there: {})",
                t.keys().map(String::as_str).collect::<Vec<_>>().join(", ")
            ))
        ),
        wrong_type: false,
    };
    if path.split('.').count() > MAX_PATH_PARTS {
        return Err(OverrideError {
            field: path.chars().take(80).collect(),
            value: value_text(value),
            requirement: format!("a path of at most {MAX_PATH_PARTS} parts"),
            wrong_type: false,
        });
    }
    let mut node = root;
    let mut walked = String::new();
    for part in path.split('.') {
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(part);
        node = match node {
            toml::Value::Table(t) => {
                if !t.contains_key(part) {
                    return Err(not_found(&walked, Some(t)));
                }
                t.get_mut(part).ok_or_else(|| not_found(&walked, None))?
            }
            toml::Value::Array(a) => part
                .parse::<usize>()
                .ok()
                .and_then(|i| a.get_mut(i))
                .ok_or_else(|| not_found(&walked, None))?,
            _ => return Err(not_found(&walked, None)),
        };
    }
    *node = typed_like(node, value, path)?;
    Ok(())
}

/// `value` as the scene's value `old` at `path` has it: the same type (an integer widens to a
/// float), or an error naming the path and the type it must have.
fn typed_like(
    old: &toml::Value,
    value: &toml::Value,
    path: &str,
) -> Result<toml::Value, OverrideError> {
    Ok(match (old, value) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
        (toml::Value::Integer(_), toml::Value::Integer(_))
        | (toml::Value::Float(_), toml::Value::Float(_))
        | (toml::Value::Boolean(_), toml::Value::Boolean(_))
        | (toml::Value::String(_), toml::Value::String(_))
        // A whole table for a table (`--set-file body_wall=walls/soft.toml`): the scene's
        // validation then checks what is in it.
        | (toml::Value::Table(_), toml::Value::Table(_)) => value.clone(),
        (old, new) => {
            return Err(OverrideError {
                field: path.to_owned(),
                // Text is shown quoted: `"2000"` is not the number 2000.
                value: match new {
                    toml::Value::String(s) => format!("{s:?}"),
                    other => value_text(other),
                },
                wrong_type: true,
                requirement: match old {
                    toml::Value::Integer(_) => "an integer, like the scene's value",
                    toml::Value::Float(_) => "a number, like the scene's value",
                    toml::Value::Boolean(_) => "true or false, like the scene's value",
                    toml::Value::String(_) => "text, like the scene's value",
                    toml::Value::Table(_) => "a table (from --set-file), like the scene's value",
                    _ => "a single value (arrays cannot be set whole)",
                }
                .into(),
            });
        }
    })
}

impl Scene {
    /// This scene with the values at dotted paths replaced, compiled whole (`file` is the scene
    /// file, for messages and relative paths). The same paths and checks as `fulcrum sweep
    /// --set`.
    pub fn with_values(
        &self,
        values: &[(&str, &toml::Value)],
        file: &Path,
    ) -> Result<CompiledScene, SceneError> {
        let mut tree = toml::Value::try_from(self).map_err(|e| SceneError::Parse {
            path: file.to_owned(),
            message: e.to_string(),
        })?;
        for (path, value) in values {
            set_path(&mut tree, path, value).map_err(|e| SceneError::Override {
                path: file.to_owned(),
                error: e,
            })?;
        }
        let mut scene = Scene::from_value(tree, file).map_err(|e| match e {
            // A type the scene does not take there: say which assignment made it.
            SceneError::Parse { path, message } => {
                let at = values
                    .iter()
                    .map(|(p, v)| format!("{p} = {}", value_text(v)))
                    .collect::<Vec<_>>()
                    .join(", ");
                SceneError::Parse {
                    path,
                    message: format!("at {at}: {message}"),
                }
            }
            other => other,
        })?;
        scene.resolve_files(file)?;
        scene.compile(file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assignments_parse_to_a_path_and_typed_values() {
        let (path, values) = parse_assignment("a.b=1, 2.5,true,ekf+refined,\"x y\"").expect("ok");
        assert_eq!(path, "a.b");
        assert_eq!(
            values,
            vec![
                toml::Value::Integer(1),
                toml::Value::Float(2.5),
                toml::Value::Boolean(true),
                toml::Value::String("ekf+refined".into()),
                toml::Value::String("x y".into()),
            ]
        );
        assert!(parse_assignment("no-equals").is_err());
        assert!(parse_assignment("a=").is_err());
        assert!(parse_assignment("=1").is_err());
    }

    #[test]
    fn values_parse_to_types() {
        assert_eq!(parse_value("1"), toml::Value::Integer(1));
        assert_eq!(parse_value("2.5"), toml::Value::Float(2.5));
        assert_eq!(parse_value("true"), toml::Value::Boolean(true));
        assert_eq!(parse_value("\"x y\""), toml::Value::String("x y".into()));
        assert_eq!(
            parse_value("ekf+refined"),
            toml::Value::String("ekf+refined".into())
        );
    }

    #[test]
    fn paths_reach_tables_and_arrays_and_integers_widen_to_floats() {
        let mut v: toml::Value =
            toml::from_str("x = 1.5\n[t]\nlist = [{ n = 3 }]\nname = \"a\"").expect("toml");
        set_path(&mut v, "x", &toml::Value::Integer(2)).expect("int to float");
        assert_eq!(v["x"], toml::Value::Float(2.0));
        set_path(&mut v, "t.list.0.n", &toml::Value::Integer(7)).expect("array");
        assert_eq!(v["t"]["list"][0]["n"], toml::Value::Integer(7));
        let e = set_path(&mut v, "t.list.1.n", &toml::Value::Integer(7)).expect_err("index");
        assert!(e.to_string().contains("t.list.1"), "{e}");
        let e = set_path(&mut v, "t.list.0.n", &toml::Value::Float(7.5)).expect_err("type");
        assert!(e.to_string().contains("an integer"), "{e}");
        let e = set_path(&mut v, "t", &toml::Value::Integer(1)).expect_err("table");
        assert!(e.to_string().contains("a table (from --set-file)"), "{e}");
        let e = set_path(&mut v, "t.list", &toml::Value::Integer(1)).expect_err("array");
        assert!(e.to_string().contains("arrays cannot be set whole"), "{e}");
        // A whole table for a table (--set-file).
        let table: toml::Value = toml::from_str("name = \"b\"").expect("toml");
        set_path(&mut v, "t", &table).expect("a table for a table");
        assert_eq!(v["t"]["name"], toml::Value::String("b".into()));
        let deep = vec!["a"; 100].join(".");
        let e = set_path(&mut v, &deep, &toml::Value::Integer(1)).expect_err("deep");
        assert!(e.to_string().contains("at most 16 parts"), "{e}");
    }
}
