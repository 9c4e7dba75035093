//! One module per command.

pub mod bench;
pub mod check_scene;
pub mod estimate;
pub mod experiment;
pub mod fit_wall;
pub mod plot;
pub mod probe_wall;
pub mod run;
pub mod sweep;
pub mod test;
