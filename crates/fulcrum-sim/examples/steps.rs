//! Steps a scene headless through the one driver and prints the time per step: the smallest
//! program to profile the world step (`perf record`, `valgrind --tool=callgrind`).
//!
//! `cargo run --release -p fulcrum-sim --example steps -- scenes/circle.toml 10`

use fulcrum_sim::run::{Observer, Runner};
use fulcrum_sim::world::World;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scene = PathBuf::from(args.next().unwrap_or_else(|| "scenes/circle.toml".into()));
    let seconds: f64 = args.next().map_or(Ok(10.0), |s| s.parse())?;
    let mut world = World::from_file(&scene)?;
    let none: &mut [&mut dyn Observer<std::convert::Infallible>] = &mut [];
    let outcome = Runner::for_duration(&world, seconds).run(&mut world, none)?;
    println!(
        "{}: {} steps in {:.3} s, {:.2} µs per step",
        scene.display(),
        outcome.steps,
        outcome.wall_clock,
        outcome.wall_clock / outcome.steps as f64 * 1e6
    );
    Ok(())
}
