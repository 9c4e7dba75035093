//! Every numeric leaf of every scene in `scenes/` set to NaN, ±inf, −1, 0, 1e300, 2^62 and a
//! string: never a panic, and either an error naming that leaf or a finished short run whose
//! summary is finite. (A wrong result with exit 0 is worse than a crash for a batch user.)

use fulcrum_experiments::{RunOptions, run_scene_value};
use fulcrum_sim::error_chain;
use fulcrum_sim::scene::Scene;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn scenes() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("scenes/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

/// Dotted paths (`a.b[2].c`) of every integer or float leaf, with a way to set them.
fn leaves(v: &toml::Value, at: &str, out: &mut Vec<String>) {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(at.to_owned()),
        toml::Value::Table(t) => {
            for (k, c) in t {
                let p = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                leaves(c, &p, out);
            }
        }
        toml::Value::Array(a) => {
            for (k, c) in a.iter().enumerate() {
                leaves(c, &format!("{at}[{k}]"), out);
            }
        }
        _ => {}
    }
}

fn set(v: &mut toml::Value, path: &str, new: toml::Value) {
    let mut cur = v;
    for part in path.split('.') {
        let mut pieces = part.split('[');
        let key = pieces.next().unwrap_or(part);
        cur = cur.get_mut(key).expect("the leaf's table");
        for index in pieces {
            let i: usize = index.trim_end_matches(']').parse().expect("an index");
            cur = cur.get_mut(i).expect("the leaf's array slot");
        }
    }
    *cur = new;
}

fn mutations() -> Vec<(&'static str, toml::Value)> {
    vec![
        ("NaN", toml::Value::Float(f64::NAN)),
        ("+inf", toml::Value::Float(f64::INFINITY)),
        ("-inf", toml::Value::Float(f64::NEG_INFINITY)),
        ("-1", toml::Value::Integer(-1)),
        ("0", toml::Value::Integer(0)),
        ("1e300", toml::Value::Float(1e300)),
        ("2^62", toml::Value::Integer(1 << 62)),
        ("a string", toml::Value::String("x".into())),
    ]
}

/// What happened to one mutated scene, `Ok` when acceptable (`true`: it ran).
fn check(path: &Path, text: &str, leaf: &str) -> Result<bool, String> {
    let last = leaf.rsplit('.').next().unwrap_or(leaf);
    let key = last.split('[').next().unwrap_or(last);
    // The table the leaf is in (`body_wall.lateral`): a type error inside an internally tagged
    // table (`kind = …`) is reported by the parser at that table, not at the key.
    let table = leaf.rsplit_once('.').map_or("", |(t, _)| t);
    // Known limit: serde's internally tagged enums (`[agent] kind = "scripted"`) lose the key of
    // a wrongly typed value below them; the parser then names the tagged table's line.
    let tagged_ancestor = ["agent", "body_wall.lateral", "incision.motion"]
        .iter()
        .any(|t| leaf.starts_with(&format!("{t}.")) && text.contains(&format!("[{t}]")))
        // A fixture's shape (`shape = { kind = … }`), written as `[fixtures.shape]`.
        || (leaf.starts_with("fixtures[")
            && leaf.contains("].shape.")
            && text.contains("[fixtures.shape]"));
    let names_it = |msg: &str| {
        msg.contains(key)
            || (!table.is_empty() && msg.contains(&format!("[{table}]")))
            || (tagged_ancestor && msg.contains("invalid type"))
            // A finite pose or target the arm cannot reach is refused as exactly that.
            || msg.contains("out of the arm's reach")
    };
    let mut scene: Scene = match toml::from_str(text) {
        Ok(s) => s,
        // The parser names the key (`a string` where a number belongs, −1 for a count).
        Err(e) => {
            let msg = e.to_string();
            return if names_it(&msg) {
                Ok(false)
            } else {
                Err(format!("parse error not naming `{key}`: {msg}"))
            };
        }
    };
    // The files it refers to (a fixture's mesh), as Scene::load reads them.
    if let Err(e) = scene.resolve_files(path) {
        let msg = e.to_string();
        return if names_it(&msg) {
            Ok(false)
        } else {
            Err(format!(
                "error reading its files not naming `{leaf}`: {msg}"
            ))
        };
    }
    // Short runs: 50 control steps, or the mutated duration itself.
    let options = RunOptions {
        duration: (leaf != "duration").then_some(0.05),
        realtime: None,
    };
    let ran = scene
        .compile(path)
        .map_err(|e| fulcrum_experiments::ExperimentError::Scene(e.into()))
        .and_then(|scene| run_scene_value(scene, &options, None, |_, _| true));
    match ran {
        Err(e) => {
            let msg = error_chain(&e);
            // The field as written (`body_wall.lateral.stiffness`), or for a vector its name.
            let field = leaf.split('[').next().unwrap_or(leaf);
            if msg.contains(field) || names_it(&msg) {
                Ok(false)
            } else {
                Err(format!("error not naming `{leaf}`: {msg}"))
            }
        }
        Ok(summary) => {
            if summary
                .rows
                .iter()
                .all(|r| r.mean.is_finite() && r.rms.is_finite() && r.max.is_finite())
                && summary.steps > 0
            {
                Ok(true)
            } else {
                Err("a summary with a non-finite value and no error".into())
            }
        }
    }
}

#[test]
fn every_numeric_leaf_of_every_scene_fails_cleanly_or_runs_finite() {
    let mut problems = Vec::new();
    let mut cases = 0;
    let mut ran = 0;
    for path in scenes() {
        // A live scene listens on a port of its own choosing here (its fixed one may be in use).
        let text = std::fs::read_to_string(&path)
            .expect("reads")
            .replace("127.0.0.1:7070", "127.0.0.1:0")
            // Nobody sends: the run lets go at its first step instead of waiting 30 s for a person.
            .replace("wait_first = 30.0", "wait_first = 0.001");
        let base: toml::Value = toml::from_str(&text).expect("parses");
        let mut paths = Vec::new();
        leaves(&base, "", &mut paths);
        for leaf in &paths {
            for (name, value) in mutations() {
                let mut v = base.clone();
                set(&mut v, leaf, value);
                let mutated = toml::to_string(&v).expect("serialises");
                let started = Instant::now();
                let outcome = std::panic::catch_unwind(|| check(&path, &mutated, leaf));
                // A fixed bound: no mutated scene may hang the run (the slowest take ~0.1 s).
                let took = started.elapsed();
                cases += 1;
                let file = path
                    .file_name()
                    .map_or(String::new(), |f| f.to_string_lossy().into());
                match outcome {
                    Err(_) => problems.push(format!("{file}: {leaf} = {name}: PANIC")),
                    Ok(Err(why)) => problems.push(format!("{file}: {leaf} = {name}: {why}")),
                    Ok(Ok(true)) => ran += 1,
                    Ok(Ok(false)) => {}
                }
                if took > Duration::from_secs(20) {
                    problems.push(format!("{file}: {leaf} = {name}: took {took:?}"));
                }
            }
        }
    }
    assert!(cases > 500, "only {cases} cases");
    // Many mutations are harmless (a seed, a zero offset): those must have run, not failed.
    assert!(ran > 100, "only {ran} of {cases} mutated scenes ran");
    eprintln!("{cases} mutated scenes: {ran} ran to a finite summary, the rest refused cleanly");
    assert!(
        problems.is_empty(),
        "{} of {cases} mutated scenes misbehaved:\n{}",
        problems.len(),
        problems.join("\n")
    );
}
