//! The default layout of a recording: the 3D view beside the plots, the time panel on
//! simulated time.

use rerun::RecordingStream;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TimeSeriesView, Vertical,
};

/// The time panel of every recording: simulated time, following the newest data (a finished
/// file opens at its end; a live stream stays at the present).
pub(crate) fn time_panel() -> rerun::blueprint::TimePanel {
    rerun::blueprint::TimePanel::new()
        .with_timeline("sim_time")
        .with_play_state(rerun::blueprint::components::PlayState::Following)
}

/// Sends the default layout of a scene recording (with a wall plot when `has_wall`).
pub(crate) fn send_blueprint(
    rec: &RecordingStream,
    has_wall: bool,
    has_fixtures: bool,
) -> Result<(), rerun::RecordingStreamError> {
    let mut plots = vec![
        TimeSeriesView::new("fulcrum error [m]")
            .with_origin("/errors/fulcrum")
            .into(),
        TimeSeriesView::new("tip error [m]")
            .with_origin("/errors/tip")
            .into(),
        TimeSeriesView::new("body wall")
            .with_origin("/body_wall")
            .into(),
    ];
    if has_wall {
        plots.push(
            TimeSeriesView::new("virtual wall penetration [m]")
                .with_origin("/wall")
                .into(),
        );
    }
    if has_fixtures {
        plots.push(
            TimeSeriesView::new("fixture penetration [m]")
                .with_origin("/fixtures")
                .into(),
        );
    }
    Blueprint::new(Horizontal::new([
        Spatial3DView::new("3D").with_origin("/world").into(),
        Vertical::new(plots).into(),
    ]))
    .with_time_panel(time_panel())
    .send(rec, BlueprintActivation::default())
}
