//! The repository's scenes and URDF, compiled into the extension so that a pip-installed
//! package has them: `fulcrum.bundled_scene("haptic-wall")` writes them (once) into a data
//! folder with the repository's layout (`scenes/…`, `urdf/…`) and returns the scene's path.

use crate::errors::bad_argument;
use pyo3::prelude::*;
use std::path::PathBuf;

const FILES: &[(&str, &str)] = &[
    (
        "scenes/circle.toml",
        include_str!("../../../scenes/circle.toml"),
    ),
    (
        "scenes/haptic-wall.toml",
        include_str!("../../../scenes/haptic-wall.toml"),
    ),
    (
        "scenes/breathing.toml",
        include_str!("../../../scenes/breathing.toml"),
    ),
    (
        "scenes/stiff-wall.toml",
        include_str!("../../../scenes/stiff-wall.toml"),
    ),
    (
        "scenes/viscoelastic.toml",
        include_str!("../../../scenes/viscoelastic.toml"),
    ),
    (
        "urdf/achilles.urdf",
        include_str!("../../../urdf/achilles.urdf"),
    ),
];

/// Where the bundled files go: `$FULCRUM_DATA_DIR`, else a folder per version in the temp dir.
fn data_dir() -> PathBuf {
    match std::env::var_os("FULCRUM_DATA_DIR") {
        Some(d) => PathBuf::from(d),
        None => std::env::temp_dir().join(format!("fulcrum-{}-data", env!("CARGO_PKG_VERSION"))),
    }
}

/// The names of the bundled scenes.
#[pyfunction]
pub fn bundled_scenes() -> Vec<&'static str> {
    FILES
        .iter()
        .filter_map(|(p, _)| p.strip_prefix("scenes/")?.strip_suffix(".toml"))
        .collect()
}

/// The path of bundled scene `name` (`circle`, `haptic-wall`, `breathing`, `stiff-wall`,
/// `viscoelastic`), written with the URDF into the data folder if it is not there yet.
#[pyfunction]
pub fn bundled_scene(name: &str) -> PyResult<PathBuf> {
    let wanted = format!("scenes/{name}.toml");
    if !FILES.iter().any(|(p, _)| *p == wanted) {
        return Err(bad_argument(
            "name",
            name,
            &format!("one of {}", bundled_scenes().join(", ")),
        ));
    }
    let dir = data_dir();
    for (rel, text) in FILES {
        let path = dir.join(rel);
        if std::fs::read_to_string(&path).is_ok_and(|t| t == *text) {
            continue;
        }
        let parent = path.parent().unwrap_or(&dir);
        std::fs::create_dir_all(parent)?;
        // Another process may write the same file: write aside, then rename into place.
        let tmp = parent.join(format!(
            ".{}.{}.tmp",
            std::process::id(),
            rel.replace('/', "_")
        ));
        std::fs::write(&tmp, text)?;
        std::fs::rename(&tmp, &path)?;
    }
    Ok(dir.join(wanted))
}
