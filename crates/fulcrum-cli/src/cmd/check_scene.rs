//! `fulcrum check-scene`: validate a scene without running it.

use anyhow::Result;
use clap::Args;
use fulcrum_sim::agent::{HandAction, HandAgent, HandPhase, Perception};
use fulcrum_sim::scene::{AgentSection, Scene};
use fulcrum_sim::world::World;
use nalgebra::Vector3;
use std::path::PathBuf;

#[derive(Args)]
pub struct CheckSceneArgs {
    /// The scene file (TOML).
    scene: PathBuf,
}

/// Stands in for a live hand: checking a scene must not open its socket (the port may be the
/// running simulation's).
struct NotListening;

impl HandAgent for NotListening {
    fn act(&mut self, _p: &Perception) -> HandAction {
        HandAction {
            force_world: Vector3::zeros(),
            phase: HandPhase::External,
            stop: None,
        }
    }
}

pub fn check_scene(args: CheckSceneArgs) -> Result<()> {
    let scene = Scene::load(&args.scene)?;
    scene.validate_expectations()?;
    let live = matches!(scene.agent, Some(AgentSection::Live(_)));
    let mut builder = World::builder(&scene);
    if live {
        // The live section itself (address, timeouts, max force) is checked by `Scene::load`.
        builder = builder.hand(Box::new(NotListening));
    }
    let world = builder.build()?;
    for w in world.warnings() {
        errln!("warning: {w}");
    }
    let arm = world.arm();
    outln!(
        "{}: ok ({} from {}, {} movable joints, instrument {} m, estimators: {}, {} expectations){}",
        args.scene.display(),
        arm.chain.robot_name,
        arm.chain.source.display(),
        arm.chain.dof(),
        arm.instrument_length,
        world
            .estimators()
            .tip_labels()
            .collect::<Vec<_>>()
            .join(", "),
        scene.expect.len(),
        if live {
            " (the live hand's socket is not opened by check-scene)"
        } else {
            ""
        }
    );
    Ok(())
}
