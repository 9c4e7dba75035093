//! The `fulcrum sweep --set` parser: each line `PATH=V1,V2,…` parsed and its values set on the
//! circle scene by path, the scene validated whole; an error naming the path, or a valid scene.
//! Never a panic, a hang or an abort. (Building worlds from valid scenes is the `scene`
//! target's job: here it would cut the rate from ~10⁴ to ~200 inputs per second.)
#![no_main]

use fulcrum_sim::overrides::parse_assignment;
use fulcrum_sim::scene::Scene;
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;
use std::sync::OnceLock;

fn base() -> &'static (Scene, PathBuf) {
    static BASE: OnceLock<(Scene, PathBuf)> = OnceLock::new();
    BASE.get_or_init(|| {
        let path = PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenes/circle.toml"
        ));
        let scene = Scene::load(&path)
            .unwrap_or_else(|e| panic!("circle.toml loads: {e}"))
            .into_scene();
        (scene, path)
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut parsed = Vec::new();
    for line in text.lines().take(8) {
        match parse_assignment(line) {
            Ok(a) => parsed.push(a),
            Err(_) => return,
        }
    }
    let (scene, path) = base();
    // Every value of every assignment, one at a time (a sweep's grid, one axis at a time).
    for (p, values) in &parsed {
        for v in values.iter().take(4) {
            if let Ok(changed) = scene.with_values(&[(p.as_str(), v)], path) {
                // A valid scene serialises and reads back to the same scene.
                let text =
                    toml::to_string(changed.scene()).unwrap_or_else(|e| panic!("serialises: {e}"));
                let back = Scene::parse(&text, path).unwrap_or_else(|e| panic!("reads back: {e}"));
                assert!(back.compile(path).is_ok(), "a valid scene stays valid");
            }
        }
    }
});
