//! What `fulcrum run` says after a scene's run: its timing, the hand's outcome and its live
//! stream, the paced loop, why the run ended early, and the summary table of
//! [`crate::summary::RunSummary`] — as lines of text, for the command to print.

use crate::summary::{HandOutcome, RunSummary, SummaryWindow};
use fulcrum_sim::agent::{LiveStats, StopReason};
use std::path::Path;

/// The report of a finished run, line by line (without their line ends): `interrupted` says
/// the run was stopped by an interrupt; the last line names the output folder `out` and the
/// recording's file when there is one.
pub fn run_report(
    summary: &RunSummary,
    interrupted: bool,
    out: &Path,
    recording: Option<&Path>,
) -> Vec<String> {
    let mut lines = vec![timing_line(summary)];
    if let Some(h) = &summary.hand {
        hand_lines(summary, h, &mut lines);
    }
    if let Some(r) = &summary.realtime {
        let [p50, p99, max] = r.period_s.map(|s| s * 1e3);
        lines.push(format!(
            "real time ({}): loop period p50 {p50:.3} ms, p99 {p99:.3} ms, max {max:.3} ms; {} deadline misses (worst {:.3} ms late)",
            r.scheduling.describe(),
            r.deadline_misses,
            r.worst_lateness_s * 1e3
        ));
    }
    ending_lines(summary, &mut lines);
    table_lines(summary, &mut lines);
    if interrupted {
        lines.push(format!(
            "interrupted after {} steps: the files hold every finished step",
            summary.steps
        ));
    }
    lines.push(match recording {
        Some(p) => format!("-> {} (recording {})", out.display(), p.display()),
        None => format!("-> {}", out.display()),
    });
    lines
}

/// Why a hand let go, in words.
pub fn describe_stop(s: &StopReason) -> String {
    match s {
        StopReason::Unsafe { value, threshold } => {
            format!("unsafe contact (vibration {value:.3} above {threshold:.3})")
        }
        StopReason::TooFast { speed, limit } => {
            format!(
                "too fast (the handle at {speed:.3} m/s, above agent.max_handle_speed = {limit:.3} m/s)"
            )
        }
        other => other.name().to_string(),
    }
}

/// Simulated and wall-clock time, the real-time factor and the samples lost.
fn timing_line(summary: &RunSummary) -> String {
    if summary.steps == 0 {
        return format!("{}: no step ran", summary.scene);
    }
    format!(
        "{}: {:.1} s simulated in {:.2} s ({:.0}× real time, {:.1} µs per step), {} samples lost",
        summary.scene,
        summary.simulated,
        summary.wall_clock,
        summary.real_time_factor(),
        summary.wall_clock / summary.steps as f64 * 1e6,
        summary.invalid_samples
    )
}

/// How the hand's task ended, how far the tip slid, and what a live stream delivered.
fn hand_lines(summary: &RunSummary, h: &HandOutcome, lines: &mut Vec<String>) {
    lines.push(match (&h.stop, h.stop_time) {
        (Some(s), Some(t)) => format!("hand let go at {t:.3} s: {}", describe_stop(s)),
        _ if summary.cut_short && h.live.as_ref().is_some_and(|l| l.accepted == 0) => {
            "the run was interrupted before anyone took the handle".to_string()
        }
        _ if summary.cut_short => format!(
            "the run was interrupted at {:.3} s with the hand still at work",
            summary.simulated
        ),
        _ => "the hand was still at work when the run ended".to_string(),
    });
    if let Some(d) = h.slide_distance {
        lines.push(format!("tip travelled {:.1} mm over the wall", d * 1e3));
    } else if h.live.is_some() && summary.rows.iter().any(|r| r.quantity.starts_with("wall_")) {
        lines.push("the tip never reached the wall".to_string());
    }
    if let Some(l) = &h.live {
        live_lines(l, summary.cut_short, lines);
    }
}

/// A live stream's counts, and its replies and command ages (or why there were none).
fn live_lines(l: &LiveStats, cut_short: bool, lines: &mut Vec<String>) {
    lines.push(format!(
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
    ));
    if l.accepted == 0 {
        lines.push(format!(
            "live stream: no command was accepted: nobody held the handle{}",
            if cut_short {
                " before the interrupt"
            } else {
                " within agent.wait_first"
            }
        ));
    } else {
        let [p50, p99, max] = l.command_age_s.map(|s| s * 1e3);
        lines.push(format!(
            "live stream: {} state replies ({} refused by the socket); command age p50 {p50:.3} ms, p99 {p99:.3} ms, max {max:.3} ms; {} steps without a new command",
            l.replies, l.reply_errors, l.repeated
        ));
        let p = &l.passivity;
        lines.push(format!(
            "coupling (passivity observer): {:.4} J from the device into the simulation at the end, least {:.4} J, largest {:.4} J; active (observed energy negative) on {} steps{}",
            p.energy_j,
            p.min_energy_j,
            p.max_energy_j,
            p.active_steps,
            if p.dissipated_j > 0.0 {
                format!("; the passivity controller dissipated {:.4} J", p.dissipated_j)
            } else {
                String::new()
            }
        ));
    }
}

/// The run ended early: the instrument left the body, or the wrist entered it.
fn ending_lines(summary: &RunSummary, lines: &mut Vec<String>) {
    if let Some((t, depth)) = summary.instrument_out {
        lines.push(format!(
            "the instrument left the body at {t:.3} s ({}): the run ends there (a scene allows re-insertion with incision.reinsertion_radius)",
            if depth <= 0.0 {
                format!("its tip {:.1} mm above the incision", -depth * 1e3)
            } else {
                format!("pushed in {:.1} mm, beyond its length", depth * 1e3)
            }
        ));
    }
    if let Some((t, above)) = summary.inside_body {
        lines.push(format!(
            "the wrist entered the body at {t:.3} s ({:.1} mm below the skin: the instrument turned over through the incision): the run ends there",
            -above * 1e3
        ));
    }
}

/// The summary's window and its table: mean, RMS and max per quantity and estimator, in mm
/// for lengths.
fn table_lines(summary: &RunSummary, lines: &mut Vec<String>) {
    lines.push(format!(
        "{}, mm or N:",
        match summary.window {
            SummaryWindow::SecondHalf => "second half of the run (after convergence)",
            SummaryWindow::HandTask => "during the hand's task (after convergence)",
            SummaryWindow::FromFirstTouch => "from the tip's first touch of the wall",
            SummaryWindow::EveryStep => "every step of the hand (no virtual wall to touch)",
        }
    ));
    lines.push(format!(
        "{:>29} {:>16} {:>10} {:>10} {:>10}",
        "quantity", "estimator", "mean", "rms", "max"
    ));
    for r in &summary.rows {
        let scale = if r.quantity.ends_with("_m") { 1e3 } else { 1.0 };
        lines.push(format!(
            "{:>29} {:>16} {:>10.3} {:>10.3} {:>10.3}",
            r.quantity.trim_end_matches("_m").trim_end_matches("_n"),
            r.estimator,
            r.mean * scale,
            r.rms * scale,
            r.max * scale
        ));
    }
    if summary.rows.is_empty() {
        lines.push(
            "(no step reached the summary's window: the summary CSV holds its header only)"
                .to_string(),
        );
    }
}
