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
            &mut world,
            RecordOptions {
                batch_rows: 100,
                ..RecordOptions::default()
            },
        )
        .expect("opens");
        for _ in 0..250 {
            let r = world.step();
            rec.record(&r, &mut world).expect("records");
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
