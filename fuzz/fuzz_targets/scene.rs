//! Scene TOML → validated scene (and its expectations) → world (URDF included): an error or a world, never a panic,
//! a hang or an abort.
#![no_main]

use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::World;
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // Paths resolve against the repository's scenes/ (the bundled URDF); a live hand would
    // bind a socket, so it stops at validation.
    let path = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/fuzz.toml"));
    // As `Scene::load` reads it: the range types and their field paths, then the whole scene.
    let Ok(scene) = Scene::parse(text, &path) else {
        return;
    };
    let Ok(scene) = scene.compile(&path) else {
        return;
    };
    // The [[expect]] tables against the scene's estimators and parts.
    let _ = scene.validate_expectations();
    if matches!(scene.agent, Some(fulcrum_sim::scene::AgentSection::Live(_))) {
        return;
    }
    if let Ok(mut world) = World::new(&scene) {
        // A few steps: the divergence guard's report check, the controller, the wall.
        for _ in 0..3 {
            let r = world.step();
            let _ = r.divergence();
        }
    }
});
