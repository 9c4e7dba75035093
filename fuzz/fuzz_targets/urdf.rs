//! URDF text → parsed and checked robot → kinematic chain: an error or a robot, never a panic
//! or a stack overflow.
#![no_main]

use fulcrum_sim::robot::{KinematicChain, parse_urdf};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz.urdf");
    if let Ok(robot) = parse_urdf(text, path)
        && let Some(last) = robot.links.last()
    {
        let _ = KinematicChain::from_urdf(&robot, path, &last.name);
    }
});
