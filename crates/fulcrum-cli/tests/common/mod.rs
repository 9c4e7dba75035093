//! What the binary's end-to-end tests share: a short circle scene of their own in a temp folder.

use std::path::{Path, PathBuf};

/// `scenes/circle.toml` in `dir` as `name.toml`: its URDF path absolute, `duration` s, its
/// sensor noise `noise_deg`, and `expect` (TOML) instead of its own expectations.
pub fn scene(dir: &Path, name: &str, duration: f64, noise_deg: f64, expect: &str) -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let base = std::fs::read_to_string(root.join("scenes/circle.toml")).expect("reads");
    let mut v: toml::Table = base.parse().expect("toml");
    v.remove("expect");
    v["robot"]["urdf"] = toml::Value::String(root.join("urdf/achilles.urdf").display().to_string());
    v["duration"] = toml::Value::Float(duration);
    v["sensors"]["wrist_noise_std_deg"] = toml::Value::Float(noise_deg);
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!("{}\n{expect}", toml::to_string(&v).expect("toml")),
    )
    .expect("writes");
    p
}
