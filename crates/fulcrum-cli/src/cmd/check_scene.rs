//! `fulcrum check-scene`: validate a scene without running it.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct CheckSceneArgs {
    /// The scene file (TOML).
    scene: PathBuf,
}

pub fn check_scene(args: CheckSceneArgs) -> Result<()> {
    let world = fulcrum_sim::world::World::from_file(&args.scene)?;
    let arm = world.arm();
    println!(
        "{}: ok ({} from {}, {} movable joints, instrument {} m, estimators: {})",
        args.scene.display(),
        arm.chain.robot_name,
        arm.chain.source.display(),
        arm.chain.dof(),
        arm.instrument_length,
        world
            .estimators()
            .tip_labels()
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
