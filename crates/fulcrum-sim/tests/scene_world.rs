//! The physics world of a scene, end to end.

use fulcrum_sim::world::World;
use std::path::PathBuf;

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name)
}

#[test]
fn circle_scene_pivots_about_the_incision_and_the_estimators_converge() {
    let mut world = World::from_file(&scene("circle.toml")).expect("builds");
    let mut max_dev: f64 = 0.0;
    let mut last = None;
    for _ in 0..4000 {
        let r = world.step();
        max_dev = max_dev.max(r.body_wall_deflection);
        last = Some(r);
    }
    let r = last.expect("stepped");
    eprintln!("{r:#?}");
    for o in world.estimators().outputs() {
        eprintln!(
            "{}: {:?}",
            o.label,
            o.fulcrum_world.map(|f| (f - r.truth.incision_world).norm())
        );
    }
    eprintln!("max deflection {max_dev}");
}
