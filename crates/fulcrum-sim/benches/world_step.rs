//! One 1 kHz step of the circle scene: controller, body wall, rapier multibody, sensors and the six
//! tip estimators of Sec. V-D (raw, filtered, EKF, EKF refined, Dong, Dong refined).
use criterion::{Criterion, criterion_group, criterion_main};
use fulcrum_sim::world::World;
use std::path::PathBuf;

fn bench(c: &mut Criterion) {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/circle.toml");
    let mut world = World::from_file(&scene).expect("builds");
    // Past the start-up transient.
    for _ in 0..2000 {
        world.step();
    }
    c.bench_function("world_step_circle_six_tips", |b| b.iter(|| world.step()));
}

criterion_group!(benches, bench);
criterion_main!(benches);
