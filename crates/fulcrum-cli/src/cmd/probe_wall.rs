//! `fulcrum probe-wall`: a virtual bench test of a scene's body wall.

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use fulcrum_experiments::probe::{Protocol, probe_wall};
use fulcrum_sim::scene::Scene;
use nalgebra::{Unit, Vector3};
use std::path::PathBuf;

#[derive(Clone, Copy, ValueEnum)]
enum ProtocolKind {
    /// A ramp to --amplitude over --ramp s, held --hold s (relaxation).
    RampHold,
    /// --amplitude · sin(2π --frequency t) for --cycles periods (hysteresis).
    Sine,
    /// --steps equal steps up to --amplitude, each over --ramp s and held --hold s.
    Steps,
}

#[derive(Args)]
pub struct ProbeWallArgs {
    /// The scene file (TOML): its `[body_wall]`, dt and physics_substeps are used.
    scene: PathBuf,
    /// The prescribed deflection.
    #[arg(long, value_enum, default_value = "ramp-hold")]
    protocol: ProtocolKind,
    /// Peak deflection, m.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.003)]
    amplitude: f64,
    /// Ramp time, s (ramp-hold, steps).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.1)]
    ramp: f64,
    /// Hold time, s (ramp-hold, steps).
    #[arg(long, allow_negative_numbers = true, default_value_t = 2.0)]
    hold: f64,
    /// Frequency, Hz (sine).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    frequency: f64,
    /// Periods (sine).
    #[arg(long, allow_negative_numbers = true, default_value_t = 3.0)]
    cycles: f64,
    /// Number of steps (steps).
    #[arg(long, default_value_t = 4)]
    steps: u32,
    /// Instrument axis, wrist towards tip, world frame.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        default_value = "0,0,-1"
    )]
    axis: Vec<f64>,
    /// Direction of the deflection, world frame (its part across the axis is used).
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        default_value = "1,0,0"
    )]
    direction: Vec<f64>,
    /// Output folder: SCENE-probe-PROTOCOL.csv (t, deflection, velocity, force) and .png.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Do not draw the force–deflection plot.
    #[arg(long)]
    no_plot: bool,
}

pub fn probe(args: ProbeWallArgs) -> Result<()> {
    let scene = Scene::load(&args.scene)?;
    fulcrum_experiments::writers::guard_inputs(scene.inputs().iter().map(|p| p.as_path()));
    let axis = Unit::new_normalize(vector("--axis", &args.axis)?);
    let direction = vector("--direction", &args.direction)?;
    let (protocol, tag) = protocol(&args);
    fulcrum_experiments::scene_run::prepare_out_dir(&args.out)?;
    let probe = probe_wall(
        &scene.body_wall,
        &protocol,
        scene.dt.get(),
        scene.physics_substeps.get(),
        axis,
        direction,
    )?;
    let name = scene.name_or(&args.scene);
    let csv = args.out.join(format!("{name}-probe-{tag}.csv"));
    // The samples before a divergence are kept, as a run keeps its steps.
    fulcrum_experiments::writers::write_table(
        &csv,
        fulcrum_experiments::probe::ProbeSample::HEADER,
        &probe.samples,
    )?;
    if let Some((step, t)) = probe.diverged {
        return Err(fulcrum_experiments::ExperimentError::Diverged {
            scene: args.scene.display().to_string(),
            step,
            t,
            quantity: "the body wall's force (beyond 1e9 N)",
            dt: scene.dt.get(),
        }
        .into());
    }
    outln!("{}", probe.summary_line(&name, tag, protocol.duration()));
    outln!("-> {}", csv.display());
    if !args.no_plot {
        let png = csv.with_extension("png");
        probe.plot(&png, &name, tag)?;
        outln!("-> {}", png.display());
    }
    Ok(())
}

/// `--axis`, `--direction`: three numbers, a finite non-zero vector.
fn vector(flag: &str, v: &[f64]) -> Result<Vector3<f64>> {
    let &[x, y, z] = v else {
        bail!("{flag} = {v:?} is invalid: it must be three numbers x,y,z");
    };
    let v = Vector3::new(x, y, z);
    if !(v.iter().all(|x| x.is_finite()) && v.norm() > 1e-9 && v.norm() < 1e9) {
        bail!("{flag} = {v:?} is invalid: it must be a finite non-zero vector");
    }
    Ok(v)
}

/// The protocol of `--protocol` with its flags, and its name in the output files.
fn protocol(args: &ProbeWallArgs) -> (Protocol, &'static str) {
    match args.protocol {
        ProtocolKind::RampHold => (
            Protocol::RampHold {
                amplitude: args.amplitude,
                ramp: args.ramp,
                hold: args.hold,
            },
            "ramp-hold",
        ),
        ProtocolKind::Sine => (
            Protocol::Sine {
                amplitude: args.amplitude,
                frequency: args.frequency,
                cycles: args.cycles,
            },
            "sine",
        ),
        ProtocolKind::Steps => (
            Protocol::Steps {
                amplitude: args.amplitude,
                count: args.steps,
                ramp: args.ramp,
                hold: args.hold,
            },
            "steps",
        ),
    }
}
