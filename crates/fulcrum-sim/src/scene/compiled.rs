//! A scene compiled once, as MuJoCo compiles its model: every section checked once into the form
//! the world is built from, with the list of every file the scene reads. A
//! [`World`](crate::world::World) is made from a [`CompiledScene`] without checking it again;
//! a scene changed after it was compiled (a sweep's point, a task's draw) is a [`Scene`] again
//! ([`CompiledScene::into_scene`]) and is compiled anew.

use super::{AgentSection, FixtureShape, LateralModel, Scene, SceneError};
use std::cell::Cell;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

thread_local! {
    /// How many scenes [`Scene::compile`] checked on this thread ([`validations_on_this_thread`]).
    static VALIDATIONS: Cell<u64> = const { Cell::new(0) };
}

/// How many times a scene has been validated on the calling thread: a run validates its scene
/// once (a test holds every command to it), whatever it builds from it.
pub fn validations_on_this_thread() -> u64 {
    VALIDATIONS.with(Cell::get)
}

/// A checked scene and what its check built: the estimator bank's labels, the live hand's socket
/// address, the files it reads. Reads as the [`Scene`] it holds (`Deref`); cannot be changed but
/// for its seed, which every value is valid for.
#[derive(Debug, Clone)]
pub struct CompiledScene {
    scene: Scene,
    path: PathBuf,
    inputs: Vec<PathBuf>,
    fulcrum_labels: Vec<String>,
    tip_labels: Vec<String>,
    live_address: Option<SocketAddr>,
}

impl std::ops::Deref for CompiledScene {
    type Target = Scene;
    fn deref(&self) -> &Scene {
        &self.scene
    }
}

impl Scene {
    /// Checks the scene once (every value and every rule across fields; the URDF-dependent
    /// checks happen when the world is built) into the form a world is made from. `path` is the
    /// scene file: errors name it, and relative paths in the scene resolve against its folder
    /// (the files must already be read: [`Scene::resolve_files`]).
    pub fn compile(self, path: &Path) -> Result<CompiledScene, SceneError> {
        VALIDATIONS.with(|n| n.set(n.get() + 1));
        let bank = self.validate(path)?;
        let live_address = match &self.agent {
            // Checked by validate: an address and port, loopback unless allowed.
            Some(AgentSection::Live(live)) => live.address.parse().ok(),
            _ => None,
        };
        let inputs = referenced_files(&self, path);
        Ok(CompiledScene {
            fulcrum_labels: bank.fulcrum_labels().map(String::from).collect(),
            tip_labels: bank.tip_labels().map(String::from).collect(),
            scene: self,
            path: path.to_owned(),
            inputs,
            live_address,
        })
    }
}

/// The files a scene reads besides its own: the URDF, a replayed hand's recording, a table
/// wall's curve, the fixtures' meshes (resolved against the scene file's folder).
fn referenced_files(scene: &Scene, path: &Path) -> Vec<PathBuf> {
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let mut files = vec![scene.urdf_path(path)];
    if let Some(AgentSection::Replay(r)) = &scene.agent {
        files.push(dir.join(&r.file));
    }
    if let LateralModel::Table(t) = &scene.body_wall.lateral
        && let Some(file) = &t.file
    {
        files.push(dir.join(file));
    }
    for f in &scene.fixtures {
        if let FixtureShape::Trimesh { file, .. } | FixtureShape::ConvexMesh { file, .. } = &f.shape
        {
            files.push(dir.join(file));
        }
    }
    files
}

impl CompiledScene {
    /// Reads and compiles the scene file at `path`, with the file's text as read (what a
    /// recording logs): a run reads its scene file once.
    pub fn read(path: &Path) -> Result<(Self, String), SceneError> {
        let text = crate::input::read_text(path, crate::input::TEXT_CAP).map_err(|message| {
            SceneError::Read {
                path: path.to_owned(),
                message,
            }
        })?;
        let mut scene = Scene::parse(&text, path)?;
        scene.resolve_files(path)?;
        let mut compiled = scene.compile(path)?;
        compiled.inputs.insert(0, path.to_owned());
        Ok((compiled, text))
    }

    /// The scene as written (read-only; [`CompiledScene::into_scene`] to change it).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The scene, to change and compile again.
    pub fn into_scene(self) -> Scene {
        self.scene
    }

    /// The scene file (errors name it; relative paths resolve against its folder).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every file the scene reads: the scene file itself when it was read from one, its URDF, a
    /// replayed recording, a table wall's curve, the fixtures' meshes. No output of a run may
    /// replace one of them.
    pub fn inputs(&self) -> &[PathBuf] {
        &self.inputs
    }

    /// The same scene with another seed (every seed is valid: nothing is checked again).
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.set_seed(seed);
        self
    }

    /// Sets the seed (every seed is valid: nothing is checked again).
    pub fn set_seed(&mut self, seed: u64) {
        self.scene.seed = seed;
    }

    /// The same scene run for `duration` instead (only the rules on the number of steps depend
    /// on it: they are checked again, nothing else).
    pub fn with_duration(mut self, duration: super::SimDuration) -> Result<Self, SceneError> {
        self.scene.duration = duration;
        self.scene.check_steps(&self.path)?;
        Ok(self)
    }

    /// The same scene without its `[[expect]]` tables (a sweep's point, a test of another run:
    /// nothing else depends on them).
    pub fn without_expectations(mut self) -> Self {
        self.scene.expect.clear();
        self
    }

    /// The fulcrum estimators' labels, in the bank's order.
    pub fn fulcrum_labels(&self) -> &[String] {
        &self.fulcrum_labels
    }

    /// The tip estimators' labels, in the bank's order.
    pub fn tip_labels(&self) -> &[String] {
        &self.tip_labels
    }

    /// The live hand's socket address (`agent.address`, parsed once), if the hand is live.
    pub fn live_address(&self) -> Option<SocketAddr> {
        self.live_address
    }

    /// Checks `[[expect]]` against the scene's estimators and parts (names unique). Not part of
    /// the compile: expectations are about the scene's own run, and a scene changed for
    /// another run (a sweep's point relabelling an estimator, a test removing the hand) is still
    /// a valid world. Whatever checks them (`fulcrum run`, `fulcrum test`, `check-scene`) calls
    /// this before it runs.
    pub fn validate_expectations(&self) -> Result<(), SceneError> {
        self.scene
            .check_expectations(&self.path, &self.fulcrum_labels, &self.tip_labels)
    }
}
