//! Bundles every scene of the repository's `scenes/` (wall files and tables included), every
//! URDF of `urdf/` and every mesh of `assets/meshes/` (the scenes' fixtures) into the extension: `$OUT_DIR/bundled_files.rs` lists them, each as
//! `(path relative to the repository, include_bytes!(absolute path))`, sorted, so a scene added
//! to `scenes/` is bundled without touching the code.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn collect(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        panic!("cannot read {}", dir.display());
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect(root, &p, out);
        } else if matches!(
            p.extension().and_then(|x| x.to_str()),
            Some("toml" | "csv" | "urdf" | "obj" | "stl")
        ) {
            out.push(p.strip_prefix(root).expect("below the root").to_owned());
        }
    }
}

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let root = manifest
        .join("../..")
        .canonicalize()
        .expect("the repository");
    let mut files = Vec::new();
    for dir in ["scenes", "urdf", "assets/meshes"] {
        println!("cargo:rerun-if-changed={}", root.join(dir).display());
        collect(&root, &root.join(dir), &mut files);
    }
    files.sort();
    let mut code = String::from("&[\n");
    for f in &files {
        let rel = f.to_str().expect("UTF-8 paths").replace('\\', "/");
        writeln!(
            code,
            "    ({rel:?}, include_bytes!({:?}) as &[u8]),",
            root.join(f).display().to_string()
        )
        .expect("writing to a String");
    }
    code.push_str("]\n");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets it"));
    std::fs::write(out.join("bundled_files.rs"), code).expect("writing OUT_DIR");
}
