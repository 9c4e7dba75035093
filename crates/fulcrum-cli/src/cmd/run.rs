//! `fulcrum run`: a scene headless.

use anyhow::{Result, bail};
use clap::Args;
use fulcrum_experiments::run_report::run_report;
use fulcrum_experiments::{RunOptions, RunOutputs, prepare_scene_read};
use fulcrum_record::{RecordOptions, RrdTarget, rrd_path};
use std::path::PathBuf;
use std::sync::atomic::Ordering;

#[derive(Args)]
pub struct RunArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// Output folder (created if missing): `<scene>.csv` per step, `<scene>-summary.csv`, and
    /// the recording `<scene>.rrd`.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Simulated seconds (default: the scene's duration; a hand may end the run sooner).
    #[arg(long)]
    duration: Option<f64>,
    /// Pace the loop to the wall clock (1 kHz for dt = 1 ms), e.g. for a live hand. The loop
    /// asks for real-time scheduling (SCHED_FIFO, locked memory) and says what it got.
    #[arg(long)]
    realtime: bool,
    /// The paced loop's SCHED_FIFO priority, 1–99 (ros2_control's default, 50).
    #[arg(long, requires = "realtime", value_parser = clap::value_parser!(u8).range(1..=99),
          default_value_t = fulcrum_sim::pacer::DEFAULT_RT_PRIORITY)]
    rt_priority: u8,
    /// Pace on the normal scheduler: no SCHED_FIFO, no locked memory (sleep, then spin).
    #[arg(long, requires = "realtime", conflicts_with_all = ["cpu", "rt_priority"])]
    no_rt: bool,
    /// Pin the paced loop to this core (0-based; one of the cores this process may use).
    #[arg(long, requires = "realtime", value_parser = a_core)]
    cpu: Option<usize>,
    /// Do not write the per-step CSV (the summary is still written).
    #[arg(long)]
    no_csv: bool,
    /// Do not record to rerun.
    #[arg(long, conflicts_with_all = ["rrd", "spawn", "connect"])]
    no_rrd: bool,
    /// Write the recording here instead of `<out>/<scene>.rrd`.
    #[arg(long, conflicts_with_all = ["spawn", "connect"])]
    rrd: Option<PathBuf>,
    /// Stream to a rerun viewer spawned for the run (needs `rerun` on the PATH).
    #[arg(long, conflicts_with = "connect")]
    spawn: bool,
    /// Stream to a running rerun viewer (optionally at this gRPC URL).
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    connect: Option<String>,
    /// Rate of the recorded 3D scene, Hz.
    #[arg(long, default_value_t = 50.0)]
    rrd_3d_hz: f64,
}

/// Asks the system for the paced loop's scheduling (`--rt-priority`, `--cpu`; nothing with
/// `--no-rt`) and says what it got; a refusal is a warning, never a failure.
fn pace(args: &RunArgs) -> fulcrum_sim::pacer::Scheduling {
    let request = fulcrum_sim::pacer::RealtimeRequest {
        priority: (!args.no_rt).then_some(args.rt_priority),
        cpu: args.cpu,
        lock_memory: !args.no_rt,
    };
    let granted = fulcrum_sim::pacer::request_realtime(&request);
    for r in &granted.refused {
        errln!("warning: real time: not granted: {r}: the loop runs without it");
    }
    outln!("real time: {}", granted.scheduling.describe());
    granted.scheduling
}

/// `--cpu`: one of the cores this process may use (a usage error otherwise, before anything runs).
fn a_core(text: &str) -> std::result::Result<usize, String> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match text.parse::<usize>() {
        Ok(c) if c < cores => Ok(c),
        _ => Err(format!(
            "{text:?} is not a core of this machine: it has {cores} for this process (0 to {})",
            cores - 1
        )),
    }
}

pub fn run(args: RunArgs) -> Result<()> {
    // The flag's name in the message; the bound is the recorder's own.
    if !(args.rrd_3d_hz > 0.0 && args.rrd_3d_hz <= fulcrum_record::MAX_RATE_3D_HZ) {
        bail!(
            "--rrd-3d-hz = {:e} is invalid: it must be in (0, 10000] Hz",
            args.rrd_3d_hz
        );
    }
    // The scene file is read once: the run and its recording use this copy.
    let (scene, text) = fulcrum_sim::scene::CompiledScene::read(&args.scene)?;
    let scene_name = scene.name_or(&args.scene);
    // No output may replace a file the scene reads: the scene, its URDF, a replayed hand's
    // recording (a replay of `out/<name>-hand.csv` into `out` would truncate it before reading
    // it), a table wall's curve, a mesh.
    fulcrum_experiments::writers::guard_inputs(scene.inputs().iter().map(|p| p.as_path()));
    let rrd = if args.no_rrd {
        None
    } else if args.spawn {
        Some(RrdTarget::Spawn)
    } else if let Some(url) = &args.connect {
        Some(RrdTarget::Connect((!url.is_empty()).then(|| url.clone())))
    } else {
        Some(RrdTarget::File(
            args.rrd
                .clone()
                .unwrap_or_else(|| rrd_path(&args.out, &scene_name)),
        ))
    };
    let outputs = RunOutputs {
        dir: args.out.clone(),
        csv: !args.no_csv,
        rrd: rrd.clone(),
        record: RecordOptions {
            rate_3d_hz: args.rrd_3d_hz,
            ..RecordOptions::default()
        },
    };
    // Ctrl-C ends the run after the current step: the CSV and the recording keep every
    // finished step and stay valid.
    let interrupted = crate::util::interrupt_flag()?;
    let bar = crate::util::progress(0, "{percent}% simulated");
    let mut options = RunOptions {
        duration: args.duration,
        realtime: None,
    };
    let live = match &scene.agent {
        Some(fulcrum_sim::scene::AgentSection::Live(live)) => Some(live.clone()),
        _ => None,
    };
    // Asked once the scene is checked, before the files and the socket are opened (the memory
    // they take is locked with the rest).
    options.realtime = args.realtime.then(|| pace(&args));
    let prepared = prepare_scene_read(scene, &text, &options, Some(&outputs))?;
    for w in prepared.world().warnings() {
        errln!("warning: {w}");
    }
    if let Some(live) = &live {
        say_live_address(live, &prepared, args.realtime);
    }
    let summary = prepared.run(|done, total| {
        if done % 100 == 0 {
            bar.set_length(total);
            bar.set_position(done);
        }
        !interrupted.load(Ordering::SeqCst)
    })?;
    bar.finish_and_clear();
    let recording = match &rrd {
        Some(RrdTarget::File(p)) => Some(p.as_path()),
        _ => None,
    };
    let stopped = interrupted.load(Ordering::SeqCst);
    for line in run_report(&summary, stopped, &args.out, recording) {
        outln!("{line}");
    }
    verdict(&summary)
}

/// Said once the socket is bound: the address a device must use (port 0 resolved).
fn say_live_address(
    live: &fulcrum_sim::scene::LiveSection,
    prepared: &fulcrum_experiments::scene_run::PreparedRun,
    realtime: bool,
) {
    // Said once the socket is bound: the port a device must use (port 0 resolved).
    let address = prepared
        .world()
        .live_address()
        .map_or_else(|| live.address.clone(), |a| a.to_string());
    outln!(
        "live hand on udp {address}{}{}; waiting up to {} s for its first command (agent.wait_first)",
        if live.allow_remote {
            " (agent.allow_remote: peers from the network are accepted)"
        } else {
            ""
        },
        if realtime {
            ""
        } else {
            "; without --realtime the loop runs as fast as it can"
        },
        live.wait_first.get()
    );
}

/// The expectations' table and verdict: `Ok` when every one passed (or there are none).
fn verdict(summary: &fulcrum_experiments::RunSummary) -> Result<()> {
    use crate::util::{EXIT_EXPECTATION_FAILED, EXIT_INTERRUPTED, Verdict};
    if let Some(why) = summary.unchecked {
        outln!("expectations not checked: {why}");
        if why == fulcrum_experiments::scene_run::Unchecked::CutShort {
            return Err(Verdict {
                code: EXIT_INTERRUPTED,
                message: format!(
                    "{}: interrupted before its expectations could be checked",
                    summary.scene
                ),
            }
            .into());
        }
        return Ok(());
    }
    if summary.checks.is_empty() {
        return Ok(());
    }
    outln!("expectations:");
    crate::util::print_checks(&summary.checks);
    let failed = summary.failed_checks().count();
    if failed > 0 {
        return Err(Verdict {
            code: EXIT_EXPECTATION_FAILED,
            message: format!(
                "{}: {failed} of {} expectations failed",
                summary.scene,
                summary.checks.len()
            ),
        }
        .into());
    }
    outln!("all {} expectations passed", summary.checks.len());
    Ok(())
}
