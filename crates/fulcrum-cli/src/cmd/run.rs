//! `fulcrum run`: a scene headless.

use anyhow::{Result, bail};
use clap::Args;
use fulcrum_experiments::{RunOptions, RunOutputs, SummaryWindow, prepare_scene_read};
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
    let (scene, text) = fulcrum_sim::scene::Scene::read(&args.scene)?;
    let scene_name = scene.name_or(&args.scene);
    // No output may replace the scene, its URDF or a replayed hand's recording (a replay of
    // `out/<name>-hand.csv` into `out` would truncate it before reading it).
    let replayed = match &scene.agent {
        Some(fulcrum_sim::scene::AgentSection::Replay(r)) => Some(
            args.scene
                .parent()
                .unwrap_or(std::path::Path::new("."))
                .join(&r.file),
        ),
        _ => None,
    };
    fulcrum_experiments::writers::guard_inputs(
        [args.scene.clone(), scene.urdf_path(&args.scene)]
            .iter()
            .chain(replayed.as_ref())
            .map(|p| p.as_path()),
    );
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
    let prepared = prepare_scene_read(scene, &text, &args.scene, &options, Some(&outputs))?;
    for w in prepared.world().warnings() {
        errln!("warning: {w}");
    }
    if let Some(live) = &live {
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
            if args.realtime {
                ""
            } else {
                "; without --realtime the loop runs as fast as it can"
            },
            live.wait_first.get()
        );
    }
    let summary = prepared.run(|done, total| {
        if done % 100 == 0 {
            bar.set_length(total);
            bar.set_position(done);
        }
        !interrupted.load(Ordering::SeqCst)
    })?;
    bar.finish_and_clear();
    if summary.steps == 0 {
        outln!("{}: no step ran", summary.scene);
    } else {
        outln!(
            "{}: {:.1} s simulated in {:.2} s ({:.0}× real time, {:.1} µs per step), {} samples lost",
            summary.scene,
            summary.simulated,
            summary.wall_clock,
            summary.real_time_factor(),
            summary.wall_clock / summary.steps as f64 * 1e6,
            summary.invalid_samples
        );
    }
    if let Some(h) = &summary.hand {
        match (&h.stop, h.stop_time) {
            (Some(s), Some(t)) => outln!("hand let go at {t:.3} s: {}", describe_stop(s)),
            _ if summary.cut_short && h.live.as_ref().is_some_and(|l| l.accepted == 0) => {
                outln!("the run was interrupted before anyone took the handle")
            }
            _ if summary.cut_short => outln!(
                "the run was interrupted at {:.3} s with the hand still at work",
                summary.simulated
            ),
            _ => outln!("the hand was still at work when the run ended"),
        }
        if let Some(d) = h.slide_distance {
            outln!("tip travelled {:.1} mm over the wall", d * 1e3);
        } else if h.live.is_some() && summary.rows.iter().any(|r| r.quantity.starts_with("wall_")) {
            outln!("the tip never reached the wall");
        }
        if let Some(l) = &h.live {
            outln!(
                "live stream: {} datagrams, {} accepted, {} dropped ({} malformed, {} non-finite, {} out of order), {} resyncs, {} lost in transit, {} from another peer (ignored), {} handovers, {} commands clamped, {} device velocities not believed",
                l.received,
                l.accepted,
                l.dropped(),
                l.malformed,
                l.non_finite,
                l.out_of_order,
                l.resyncs,
                l.lost,
                l.foreign,
                l.handovers,
                l.clamped,
                l.implausible_velocity
            );
            if l.accepted == 0 {
                outln!(
                    "live stream: no command was accepted: nobody held the handle{}",
                    if summary.cut_short {
                        " before the interrupt"
                    } else {
                        " within agent.wait_first"
                    }
                );
            } else {
                let [p50, p99, max] = l.command_age_s.map(|s| s * 1e3);
                outln!(
                    "live stream: {} state replies ({} refused by the socket); command age p50 {p50:.3} ms, p99 {p99:.3} ms, max {max:.3} ms; {} steps without a new command",
                    l.replies,
                    l.reply_errors,
                    l.repeated
                );
            }
        }
    }
    if let Some(r) = &summary.realtime {
        let [p50, p99, max] = r.period_s.map(|s| s * 1e3);
        outln!(
            "real time ({}): loop period p50 {p50:.3} ms, p99 {p99:.3} ms, max {max:.3} ms; {} deadline misses (worst {:.3} ms late)",
            r.scheduling.describe(),
            r.deadline_misses,
            r.worst_lateness_s * 1e3
        );
    }
    if let Some((t, depth)) = summary.instrument_out {
        outln!(
            "the instrument left the body at {t:.3} s ({}): the run ends there (a scene allows re-insertion with incision.reinsertion_radius)",
            if depth <= 0.0 {
                format!("its tip {:.1} mm above the incision", -depth * 1e3)
            } else {
                format!("pushed in {:.1} mm, beyond its length", depth * 1e3)
            }
        );
    }
    if let Some((t, above)) = summary.inside_body {
        outln!(
            "the wrist entered the body at {t:.3} s ({:.1} mm below the skin: the instrument turned over through the incision): the run ends there",
            -above * 1e3
        );
    }
    outln!(
        "{}, mm or N:",
        match summary.window {
            SummaryWindow::SecondHalf => "second half of the run (after convergence)",
            SummaryWindow::HandTask => "during the hand's task (after convergence)",
            SummaryWindow::FromFirstTouch => "from the tip's first touch of the wall",
            SummaryWindow::EveryStep => "every step of the hand (no virtual wall to touch)",
        }
    );
    outln!(
        "{:>29} {:>16} {:>10} {:>10} {:>10}",
        "quantity",
        "estimator",
        "mean",
        "rms",
        "max"
    );
    for r in &summary.rows {
        let scale = if r.quantity.ends_with("_m") { 1e3 } else { 1.0 };
        outln!(
            "{:>29} {:>16} {:>10.3} {:>10.3} {:>10.3}",
            r.quantity.trim_end_matches("_m").trim_end_matches("_n"),
            r.estimator,
            r.mean * scale,
            r.rms * scale,
            r.max * scale
        );
    }
    if summary.rows.is_empty() {
        outln!("(no step reached the summary's window: the summary CSV holds its header only)");
    }
    if interrupted.load(Ordering::SeqCst) {
        outln!(
            "interrupted after {} steps: the files hold every finished step",
            summary.steps
        );
    }
    match &rrd {
        Some(RrdTarget::File(p)) => {
            outln!("-> {} (recording {})", args.out.display(), p.display())
        }
        _ => outln!("-> {}", args.out.display()),
    }
    verdict(&summary)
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

pub fn describe_stop(s: &fulcrum_sim::agent::StopReason) -> String {
    match s {
        fulcrum_sim::agent::StopReason::Unsafe { value, threshold } => {
            format!("unsafe contact (vibration {value:.3} above {threshold:.3})")
        }
        fulcrum_sim::agent::StopReason::TooFast { speed, limit } => {
            format!(
                "too fast (the handle at {speed:.3} m/s, above agent.max_handle_speed = {limit:.3} m/s)"
            )
        }
        other => other.name().to_string(),
    }
}
