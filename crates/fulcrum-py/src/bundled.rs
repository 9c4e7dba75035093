//! The repository's scenes and URDFs, compiled into the extension so that a pip-installed
//! package has them: `fulcrum.bundled_scene("haptic-wall")` writes them (once) into a data
//! folder with the repository's layout (`scenes/…`, `urdf/…`, `assets/meshes/…`) and returns the scene's path.
//! The list is made by `build.rs` from `scenes/`, `urdf/` and `assets/meshes/`: every scene is
//! bundled, with the files it refers to.

use crate::errors::bad_argument;
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};

/// (path relative to the repository, content), sorted by path.
const FILES: &[(&str, &[u8])] = include!(concat!(env!("OUT_DIR"), "/bundled_files.rs"));

/// A digest of every bundled file (the folder of one build's files).
fn digest() -> u64 {
    // `DefaultHasher::new` has fixed keys: the same files give the same folder in every
    // process of a build.
    let mut h = std::hash::DefaultHasher::new();
    FILES.hash(&mut h);
    h.finish()
}

/// Where the bundled files go: `$FULCRUM_DATA_DIR`, else a folder of this user's cache
/// (`$XDG_CACHE_HOME`, else `~/.cache`), one per version and build, created private (0700).
fn data_dir() -> PyResult<PathBuf> {
    if let Some(d) = std::env::var_os("FULCRUM_DATA_DIR") {
        return Ok(PathBuf::from(d));
    }
    let cache = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .ok_or_else(|| {
            PyOSError::new_err(
                "no cache folder for the bundled scenes: neither XDG_CACHE_HOME nor HOME is set \
                 (set FULCRUM_DATA_DIR to a folder of your own)",
            )
        })?;
    Ok(cache.join("fulcrum").join(format!(
        "data-{}-{:016x}",
        env!("CARGO_PKG_VERSION"),
        digest()
    )))
}

/// Creates `dir` (and its parents) readable by this user only.
fn create_private(dir: &Path) -> std::io::Result<()> {
    let mut b = std::fs::DirBuilder::new();
    b.recursive(true);
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut b, 0o700);
    b.create(dir)
}

/// The names of the bundled scenes (every `scenes/*.toml` of the repository the package was
/// built from).
#[pyfunction]
pub fn bundled_scenes() -> Vec<&'static str> {
    FILES
        .iter()
        .filter_map(|(p, _)| p.strip_prefix("scenes/")?.strip_suffix(".toml"))
        .filter(|name| !name.contains('/'))
        .collect()
}

/// The path of bundled scene `name` (one of `bundled_scenes()`), written with the URDFs and the
/// wall files into the data folder if it is not there yet.
#[pyfunction]
pub fn bundled_scene(name: &str) -> PyResult<PathBuf> {
    let wanted = format!("scenes/{name}.toml");
    if !bundled_scenes().contains(&name) {
        return Err(bad_argument(
            "name",
            format!("{name:?}"),
            &format!("one of {}", bundled_scenes().join(", ")),
        ));
    }
    let dir = data_dir()?;
    let io = |what: &Path, e: std::io::Error| {
        PyOSError::new_err(format!(
            "{}: {e} (the bundled scenes' folder)",
            what.display()
        ))
    };
    for (rel, content) in FILES {
        let path = dir.join(rel);
        if std::fs::read(&path).is_ok_and(|t| t == *content) {
            continue;
        }
        let parent = path.parent().unwrap_or(&dir);
        create_private(parent).map_err(|e| io(parent, e))?;
        // Another process may write the same file: write aside, then rename into place.
        let tmp = parent.join(format!(
            ".{}.{}.tmp",
            std::process::id(),
            rel.replace('/', "_")
        ));
        std::fs::write(&tmp, content).map_err(|e| io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| io(&path, e))?;
    }
    Ok(dir.join(wanted))
}
