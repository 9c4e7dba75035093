//! `lateral = { kind = "table", file = … }`: the CSV is read relative to the scene, a bad file is
//! an error naming its line, and a scene with a table runs (same numbers as the linear wall for a
//! linear table).

use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::World;
use std::path::{Path, PathBuf};

/// circle.toml in `dir` with `lateral` instead of its wall and an absolute URDF path.
fn scene_with(dir: &Path, lateral: &str) -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("scenes/circle.toml")).expect("reads");
    let text = text
        .replace(
            "\"../urdf/achilles.urdf\"",
            &format!(
                "{:?}",
                root.join("urdf/achilles.urdf").display().to_string()
            ),
        )
        .replace(
            "lateral = { kind = \"linear\", stiffness = 2000.0, damping = 5.0 }",
            lateral,
        );
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).expect("writes");
    p
}

#[test]
fn a_bad_table_file_is_an_error_naming_its_line() {
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::create_dir_all(dir.path().join("walls")).expect("mkdir");
    let p = scene_with(
        dir.path(),
        "lateral = { kind = \"table\", file = \"walls/wall.csv\", damping = 5.0 }",
    );
    let cases = [
        (
            "deflection,force\n0,0\n0.001,2\n0.002,1.5\n",
            "wall.csv:4",
            "must not decrease",
        ),
        (
            "deflection,force\n0,0\n0.001,2\n0.001,3\n",
            "wall.csv:4",
            "must increase",
        ),
        (
            "deflection,force\n0,0\n0.001,abc\n",
            "wall.csv:3",
            "\"abc\" is not a number",
        ),
        (
            "deflection,force\n0,0\n0.001,inf\n",
            "wall.csv:3",
            "not finite",
        ),
        (
            "x,force\n0,0\n0.001,2\n",
            "wall.csv:1",
            "missing column `deflection`",
        ),
        (
            "deflection,force,force\n0,0,0\n0.001,2,2\n",
            "wall.csv:1",
            "column `force` appears more than once",
        ),
        ("deflection,force\n0,0\n", "wall.csv", "fewer than 2"),
        (
            "deflection,force\n0,0\n0.001\n",
            "wall.csv:3",
            "found record with 1 field",
        ),
    ];
    for (csv, at, why) in cases {
        std::fs::write(dir.path().join("walls/wall.csv"), csv).expect("writes");
        let e = Scene::load(&p).expect_err(csv).to_string();
        assert!(
            e.contains("body_wall.lateral.file") && e.contains(at) && e.contains(why),
            "{csv:?}: {e}"
        );
    }
    std::fs::remove_file(dir.path().join("walls/wall.csv")).expect("rm");
    let e = Scene::load(&p).expect_err("missing").to_string();
    assert!(e.contains("walls/wall.csv"), "{e}");
    let p = scene_with(
        dir.path(),
        "lateral = { kind = \"table\", file = \"w.csv\", points = [[0.0, 0.0], [0.001, 1.0]] }",
    );
    let e = Scene::load(&p).expect_err("both").to_string();
    assert!(e.contains("not both"), "{e}");
    // Neither, or an empty path: said as such (it used to be "must be a monotone table").
    for (lateral, why) in [
        ("lateral = { kind = \"table\" }", "give `file`"),
        (
            "lateral = { kind = \"table\", file = \"\" }",
            "empty: give the path",
        ),
    ] {
        let p = scene_with(dir.path(), lateral);
        let e = Scene::load(&p).expect_err(lateral).to_string();
        assert!(
            e.contains(why) && !e.contains("monotone force–deflection table"),
            "{lateral}: {e}"
        );
    }
    // A file that never ends (here 17 MiB of zeros, as `/dev/zero` would give): refused by the
    // bytes read, not by the size the file system reports, and without reading it all.
    let zeros = dir.path().join("walls/zeros.csv");
    std::fs::File::create(&zeros)
        .and_then(|f| f.set_len(17 << 20))
        .expect("a sparse file");
    let p = scene_with(
        dir.path(),
        "lateral = { kind = \"table\", file = \"walls/zeros.csv\" }",
    );
    let e = Scene::load(&p).expect_err("too long").to_string();
    assert!(
        e.contains("body_wall.lateral.file") && e.contains("over 16 MiB"),
        "{e}"
    );
}

#[test]
fn a_linear_table_runs_as_the_linear_wall() {
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::write(
        dir.path().join("wall.csv"),
        "# a 2 kN/m wall, measured\ndeflection,force\n0.0,0.0\n0.001,2.0\n0.002,4.0\n0.01,20.0\n",
    )
    .expect("writes");
    let table = scene_with(
        dir.path(),
        "lateral = { kind = \"table\", file = \"wall.csv\", damping = 5.0 }",
    );
    let run = |p: &Path| {
        let scene = Scene::load(p).expect("loads");
        let mut world = World::from_scene(&scene, p).expect("builds");
        (0..1500).map(|_| world.step().truth.tip_world).last()
    };
    let tip_table = run(&table).expect("tip");
    let linear = scene_with(
        dir.path(),
        "lateral = { kind = \"linear\", stiffness = 2000.0, damping = 5.0 }",
    );
    let tip_linear = run(&linear).expect("tip");
    // The same spring: the interpolation reproduces linear data to rounding (1e-12 N here), so
    // after 1.5 s the two runs agree to far below the wall's 0.1 mm deflection.
    assert!(
        (tip_table - tip_linear).norm() < 1e-6,
        "{tip_table} vs {tip_linear}"
    );
    // Set by path (a sweep, Python's Scene.set): the file is read again for the new scene.
    let scene = Scene::load(&table).expect("loads");
    let v = toml::Value::Float(10.0);
    let changed = scene
        .with_values(&[("body_wall.lateral.damping", &v)], &table)
        .expect("a changed table scene");
    World::from_scene(&changed, &table).expect("builds");
}
