//! Bad scenes and URDFs are refused with an error naming the file, the field and the value, and
//! never a panic. Every scene shipped in `scenes/` parses and runs.

use fulcrum_sim::world::World;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The circle scene with its URDF path made absolute and `edit` applied to the text.
fn scene_with(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenes/circle.toml")).expect("reads");
    let urdf = repo().join("urdf/achilles.urdf");
    let text = text.replace(
        "\"../urdf/achilles.urdf\"",
        &format!("{:?}", urdf.display().to_string()),
    );
    let path = dir.join("scene.toml");
    std::fs::write(&path, edit(text)).expect("writes");
    path
}

use fulcrum_sim::error_chain as message;

fn refused(path: &Path, needles: &[&str]) {
    let err = match World::from_file(path) {
        Ok(_) => panic!("{} was accepted", path.display()),
        Err(e) => message(&e),
    };
    for n in needles {
        assert!(err.contains(n), "error lacks {n:?}: {err}");
    }
}

#[test]
fn missing_urdf_names_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = scene_with(dir.path(), |t| {
        t.replace(
            &repo().join("urdf/achilles.urdf").display().to_string(),
            "/nonexistent/arm.urdf",
        )
    });
    refused(&p, &["/nonexistent/arm.urdf", "cannot read"]);
}

#[test]
fn malformed_urdf_names_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let urdf = dir.path().join("broken.urdf");
    std::fs::write(&urdf, "<robot name=\"x\"><link name=\"a\"></robot").expect("writes");
    let p = scene_with(dir.path(), |t| {
        t.replace(
            &repo().join("urdf/achilles.urdf").display().to_string(),
            &urdf.display().to_string(),
        )
    });
    refused(&p, &["broken.urdf", "not a valid URDF"]);
}

#[test]
fn joint_or_link_not_in_the_urdf_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = scene_with(dir.path(), |t| t.replace("\"j_elbow\"]", "\"j_knee\"]"));
    refused(&p, &["achilles.urdf", "j_knee", "j_elbow"]);
    let p = scene_with(dir.path(), |t| {
        t.replace(
            "instrument_link = \"instrument\"",
            "instrument_link = \"scalpel\"",
        )
    });
    refused(&p, &["achilles.urdf", "scalpel"]);
}

#[test]
fn non_positive_mass_or_length_is_named_with_its_value() {
    let dir = tempfile::tempdir().expect("tempdir");
    let urdf_text = std::fs::read_to_string(repo().join("urdf/achilles.urdf")).expect("reads");
    let massless = urdf_text.replace("<mass value=\"0.09\"/>", "<mass value=\"0\"/>");
    assert_ne!(massless, urdf_text, "the edit applies");
    let urdf = dir.path().join("massless.urdf");
    std::fs::write(&urdf, massless).expect("writes");
    let p = scene_with(dir.path(), |t| {
        t.replace(
            &repo().join("urdf/achilles.urdf").display().to_string(),
            &urdf.display().to_string(),
        )
    });
    refused(&p, &["massless.urdf", "`instrument`", "inertial.mass = 0"]);
    let p = scene_with(dir.path(), |t| {
        t.replace("instrument_length = 0.4", "instrument_length = -0.4")
    });
    refused(&p, &["scene.toml", "robot.instrument_length = -0.4"]);
}

#[test]
fn unknown_keys_and_negative_stiffness_are_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = scene_with(dir.path(), |t| t.replace("seed = 1", "seed = 1\nsede = 2"));
    refused(&p, &["scene.toml", "sede"]);
    let p = scene_with(dir.path(), |t| {
        t.replace("stiffness = 2000.0", "stiffness = -5.0")
    });
    refused(&p, &["scene.toml", "body_wall.lateral.stiffness = -5"]);
    let p = scene_with(dir.path(), |t| {
        t.replace(
            "wrist_noise_std_deg = 0.2",
            "wrist_noise_std_deg = \"a lot\"",
        )
    });
    refused(&p, &["scene.toml", "wrist_noise_std_deg"]);
}

#[test]
fn a_wrong_type_is_said_in_words_with_its_number_short_and_its_own_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    // serde would print 1e300 as 301 digits and say "expected usize".
    let p = scene_with(dir.path(), |t| {
        t.replace("buffer_len = 20", "buffer_len = 1e300")
    });
    let line = std::fs::read_to_string(&p)
        .expect("reads")
        .lines()
        .position(|l| l.contains("1e300"))
        .expect("written")
        + 1;
    refused(
        &p,
        &[
            &format!("estimators.dong[0].buffer_len (line {line})"),
            "floating point `1e300`, expected a whole number ≥ 0",
        ],
    );
    // Below `[agent]` (an internally tagged table, whose span is the whole table), the line is
    // the key's own, not the table header's.
    let text = std::fs::read_to_string(repo().join("scenes/haptic-wall.toml")).expect("reads");
    let text = text
        .replace(
            "\"../urdf/achilles.urdf\"",
            &format!(
                "{:?}",
                repo().join("urdf/achilles.urdf").display().to_string()
            ),
        )
        .replace("stiffness = 400.0, damping", "stiffness = \"x\", damping");
    let line = text
        .lines()
        .position(|l| l.contains("stiffness = \"x\""))
        .expect("edited")
        + 1;
    let p = dir.path().join("agent.toml");
    std::fs::write(&p, &text).expect("writes");
    refused(
        &p,
        &[&format!(
            "agent.subject.stiffness (line {line}): invalid type: string \"x\", expected a number"
        )],
    );
    // The same key in an `[agent.subject]` table of its own: its line there.
    let subject = text
        .lines()
        .find(|l| l.starts_with("subject = "))
        .expect("subject")
        .to_owned();
    let table = subject
        .trim_start_matches("subject = {")
        .trim_end_matches('}')
        .split(", ")
        .collect::<Vec<_>>()
        .join("\n");
    let text = format!(
        "{}\n[agent.subject]\n{table}\n",
        text.replace(&format!("{subject}\n"), "")
    );
    let line = text
        .lines()
        .position(|l| l.contains("stiffness = \"x\""))
        .expect("moved")
        + 1;
    std::fs::write(&p, &text).expect("writes");
    refused(&p, &[&format!("agent.subject.stiffness (line {line})")]);
}

#[test]
fn every_scene_in_scenes_parses_and_runs_briefly() {
    let mut n = 0;
    for entry in std::fs::read_dir(repo().join("scenes")).expect("scenes/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let mut scene = fulcrum_sim::scene::Scene::load(&path)
                .unwrap_or_else(|e| panic!("{}: {}", path.display(), message(&e)))
                .into_scene();
            // A live scene listens on a port of its own choosing here (its fixed one may be in
            // use).
            if let Some(fulcrum_sim::scene::AgentSection::Live(live)) = &mut scene.agent {
                live.address = "127.0.0.1:0".into();
            }
            let mut world = World::from_scene(&scene, &path)
                .unwrap_or_else(|e| panic!("{}: {}", path.display(), message(&e)));
            for _ in 0..500 {
                let r = world.step();
                assert!(
                    r.truth.wrist_world.coords.iter().all(|v| v.is_finite()),
                    "{}",
                    path.display()
                );
                // Half a second in, the instrument still passes through the incision.
                assert!(
                    r.body_wall_deflection < 0.01,
                    "{}: deflection {}",
                    path.display(),
                    r.body_wall_deflection
                );
            }
            n += 1;
        }
    }
    assert!(n >= 4, "found {n} scenes");
}
