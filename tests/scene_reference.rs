//! docs/scene-reference.md names every key a scene can hold: every key of every shipped scene
//! (`scenes/*.toml`) and wall (`scenes/walls/*.toml`), as the schema writes them back with their
//! defaults (so a key a scene leaves out is there too), and of the section variants no shipped
//! scene uses (a replayed hand). A key added to the schema and to a scene but not to the
//! reference fails here, naming it.

use fulcrum_sim::scene::{AgentSection, ReplaySection, Scene};
use std::collections::BTreeSet;
use std::path::PathBuf;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Every dotted key of `value` under `prefix` (array indices dropped: `fixtures.shape.kind`).
fn keys(prefix: &str, value: &toml::Value, out: &mut BTreeSet<String>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match v {
                    toml::Value::Table(_) => keys(&key, v, out),
                    toml::Value::Array(items) if items.iter().any(|i| i.is_table()) => {
                        for i in items {
                            keys(&key, i, out);
                        }
                    }
                    _ => {
                        out.insert(key);
                    }
                }
            }
        }
        _ => {
            out.insert(prefix.to_string());
        }
    }
}

fn scene_keys(scene: &Scene, out: &mut BTreeSet<String>) {
    let text = toml::to_string(scene).expect("serialises");
    let value: toml::Value = toml::from_str(&text).expect("reads back");
    keys("", &value, out);
}

#[test]
fn every_key_of_the_schema_is_in_the_scene_reference() {
    let mut all = BTreeSet::new();
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(repo().join("scenes"))
        .expect("scenes/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenes.sort();
    let circle = repo().join("scenes/circle.toml");
    for p in &scenes {
        scene_keys(&Scene::load(p).expect("loads"), &mut all);
    }
    // The walls, as the body_wall section of a scene.
    for e in std::fs::read_dir(repo().join("scenes/walls")).expect("walls/") {
        let p = e.expect("entry").path();
        let text = std::fs::read_to_string(&p).expect("reads");
        let value: toml::Value = toml::from_str(&text).expect("a table");
        keys("body_wall", &value, &mut all);
    }
    // A replayed hand: no shipped scene has one.
    let mut s = Scene::load(&circle).expect("loads").into_scene();
    s.agent = Some(AgentSection::Replay(ReplaySection::new(
        std::path::Path::new("hand.csv"),
    )));
    scene_keys(&s, &mut all);
    let reference = std::fs::read_to_string(repo().join("docs/scene-reference.md"))
        .expect("docs/scene-reference.md");
    let missing: Vec<&String> = all
        .iter()
        .filter(|k| !reference.contains(&format!("`{k}`")))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/scene-reference.md lacks {} of {} keys: {missing:#?}",
        missing.len(),
        all.len()
    );
}
