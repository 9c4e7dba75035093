//! Regression (issue 11): a URDF whose masses, inertias or origins are not physical, or that is
//! not a tree, or that nests deeper than any URDF, is refused before anything is built, naming
//! the link or joint and the field. (NaN inertia, infinite mass, an origin at infinity and a
//! non-positive-definite inertia used to build a world that went NaN; 50 000 nested elements
//! overflowed the stack.)

use fulcrum_sim::error_chain;
use fulcrum_sim::robot::read_urdf;
use std::path::PathBuf;

fn achilles() -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/achilles.urdf");
    std::fs::read_to_string(p).expect("reads")
}

fn refused(text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("robot.urdf");
    std::fs::write(&p, text).expect("writes");
    let err = error_chain(&read_urdf(&p).expect_err("refused"));
    for n in needles.iter().chain(&["robot.urdf"]) {
        assert!(err.contains(n), "{n:?} missing from: {err}");
    }
}

#[test]
fn the_bundled_arm_is_sane() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/achilles.urdf");
    read_urdf(&p).expect("achilles.urdf passes");
}

#[test]
fn unphysical_links_and_joints_are_refused_naming_them() {
    let base = achilles();
    let turret_inertia =
        r#"<inertia ixx="0.004" iyy="0.004" izz="0.003" ixy="0" ixz="0" iyz="0"/>"#;
    assert!(base.contains(turret_inertia));
    for (from, to, needles) in [
        (
            turret_inertia,
            turret_inertia.replace("0.004\" iyy", "NaN\" iyy"),
            vec!["turret", "inertial.inertia"],
        ),
        (
            r#"<mass value="1.5"/>"#,
            r#"<mass value="inf"/>"#.to_string(),
            vec!["turret", "inertial.mass"],
        ),
        (
            r#"<mass value="1.5"/>"#,
            r#"<mass value="-1"/>"#.to_string(),
            vec!["turret", "inertial.mass"],
        ),
        (
            turret_inertia,
            turret_inertia.replace("ixx=\"0.004\"", "ixx=\"-0.004\""),
            vec!["turret", "positive definite"],
        ),
        (
            turret_inertia,
            turret_inertia.replace("izz=\"0.003\"", "izz=\"0.03\""),
            vec!["turret", "triangle inequality"],
        ),
        (
            r#"<origin xyz="0 0 0.15"/>"#,
            r#"<origin xyz="0 0 inf"/>"#.to_string(),
            vec!["j_shoulder", "origin"],
        ),
        (
            r#"<link name="upper_arm">"#,
            r#"<link name="turret">"#.to_string(),
            vec!["two links", "turret"],
        ),
    ] {
        assert!(base.contains(from), "achilles.urdf has no {from}");
        refused(&base.replacen(from, &to, 1), &needles);
    }
}

#[test]
fn nesting_deeper_than_any_urdf_is_refused_without_recursion() {
    let deep = format!(
        "<robot name=\"r\">{}{}</robot>",
        "<a>".repeat(50_000),
        "</a>".repeat(50_000)
    );
    refused(&deep, &["nested", "50001"]);
}
