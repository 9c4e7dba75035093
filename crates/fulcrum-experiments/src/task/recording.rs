//! A task's episodes recorded to `.rrd` files (one file per episode, never over another's).

use super::{TaskEnv, TaskError};
use fulcrum_sim::world::StepReport;
use std::path::{Path, PathBuf};

impl TaskEnv {
    /// The next free `<scene>-episode-<k>.rrd` of `dir`, claimed (created empty, never an
    /// existing file): envs sharing a folder, a pickled copy or another process never write
    /// over each other's episodes.
    pub(super) fn new_recording_file(&mut self, dir: &Path) -> Result<PathBuf, TaskError> {
        let name = self.scene.name_or(&self.path);
        let folder = |e: std::io::Error| TaskError::Folder {
            folder: dir.to_owned(),
            message: e.to_string(),
        };
        for _ in 0..1_000_000 {
            let file = dir.join(format!("{name}-episode-{:04}.rrd", self.episodes));
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&file)
            {
                Ok(_) => return Ok(file),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => self.episodes += 1,
                Err(e) => return Err(folder(e)),
            }
        }
        Err(folder(std::io::Error::other(
            "a million recordings already",
        )))
    }

    pub(super) fn record(&mut self, report: &StepReport) -> Result<(), TaskError> {
        if let Some(r) = self.episode.recorder.as_mut() {
            r.record(report, &self.world)?;
        }
        Ok(())
    }

    /// Closes the episode's recording, if any (done by [`TaskEnv::reset`] and on drop).
    pub fn finish_recording(&mut self) -> Result<(), TaskError> {
        if let Some(r) = self.episode.recorder.take() {
            r.finish()?;
        }
        Ok(())
    }
}
