//! Recording a short run; a recorder dropped mid-run (an error, an interrupt) still leaves its
//! file. The file is read back by rerun's own tools in `.ci/run` (tests/rrd/check_rrd.py).

use fulcrum_record::{RecordOptions, RrdRecorder, RrdTarget, entity_name};
use fulcrum_sim::world::World;
use std::path::PathBuf;

fn scene() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/circle.toml")
}

#[test]
fn labels_become_plain_entity_names() {
    assert_eq!(entity_name("ekf+refined"), "ekf_refined");
    assert_eq!(entity_name("dong20"), "dong20");
}

#[test]
fn a_short_run_and_a_dropped_recorder_both_leave_a_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, finish) in [("finished", true), ("dropped", false)] {
        let path = dir.path().join(format!("{name}.rrd"));
        let mut world = World::from_file(&scene()).expect("builds");
        let mut rec = RrdRecorder::new(
            &RrdTarget::File(path.clone()),
            name,
            "duration = 1.0",
            &world,
            RecordOptions {
                batch_rows: 100,
                ..RecordOptions::default()
            },
        )
        .expect("opens");
        for _ in 0..250 {
            let r = world.step();
            rec.record(&r, &world).expect("records");
        }
        if finish {
            rec.finish().expect("finishes");
        } else {
            drop(rec);
        }
        let size = std::fs::metadata(&path).expect("file").len();
        // 250 steps of 15 series plus 12 frames of 3D: tens of kB; an empty recording is < 1 kB.
        assert!(size > 10_000, "{name}: {size} bytes");
    }
}

#[test]
fn a_kinematic_stream_and_a_haptic_scene_record_too() {
    use fulcrum_estimation::Sample;
    use fulcrum_record::StreamRecorder;
    use nalgebra::Point3;
    let dir = tempfile::tempdir().expect("tempdir");
    // A kinematic stream: wrist on a circle, the instrument through the origin.
    let path = dir.path().join("stream.rrd");
    let config = fulcrum_sim::EstimatorsConfig::default();
    let mut bank = config.build().expect("bank");
    let labels: Vec<String> = bank.fulcrum_labels().map(str::to_owned).collect();
    let mut rec = StreamRecorder::new(
        &RrdTarget::File(path.clone()),
        "stream",
        "kind = \"test\"",
        &labels,
        0.4,
        1e-3,
        RecordOptions::default(),
    )
    .expect("opens");
    for k in 0..1500 {
        let t = k as f64 * 1e-3;
        let p = Point3::new(0.075 * (3.0 * t).cos(), 0.075 * (3.0 * t).sin(), 0.25);
        let sample = Sample {
            t,
            p_world: p.coords,
            dir_world: (Point3::origin() - p).normalize(),
        };
        let _ = bank.update(&sample);
        rec.record(&sample, &p, &Point3::origin(), bank.outputs())
            .expect("records");
    }
    drop(rec);
    let stream_len = std::fs::metadata(&path).expect("stream file").len();
    assert!(stream_len > 20_000, "{stream_len} bytes");

    // The haptic scene: wall plane, hand and wall-force arrows, penetration series.
    let path = dir.path().join("haptic.rrd");
    let haptic = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/haptic-wall.toml");
    let mut world = World::from_file(&haptic).expect("builds");
    let mut rec = RrdRecorder::new(
        &RrdTarget::File(path.clone()),
        "haptic",
        "",
        &world,
        RecordOptions::default(),
    )
    .expect("opens");
    for _ in 0..1200 {
        let r = world.step();
        assert!(r.wall.is_some() && r.hand.is_some());
        rec.record(&r, &world).expect("records");
    }
    rec.finish().expect("finishes");
    assert!(std::fs::metadata(&path).expect("haptic file").len() > stream_len);
}
