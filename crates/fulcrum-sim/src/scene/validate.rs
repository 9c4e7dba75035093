//! Checking a scene: every value, and the rules across fields and sections ([`Scene::compile`]
//! calls it once).

use super::*;

impl Scene {
    /// Checks every value (the URDF-dependent checks happen when the world is built), and gives
    /// the estimator bank it built to check `[estimators]`.
    pub(super) fn validate(
        &self,
        path: &Path,
    ) -> Result<fulcrum_estimation::EstimatorBank, SceneError> {
        self.check_values(path)?;
        self.check_steps(path)?;
        self.check_robot(path)?;
        self.check_models(path)?;
        self.check_parts(path)?;
        self.check_fixtures(path)?;
        self.check_agent(path)?;
        self.build_estimators(path)
    }

    /// Every number finite and of a plausible magnitude; the name a file name.
    fn check_values(&self, path: &Path) -> Result<(), SceneError> {
        // Every number of the scene, wherever it is: finite and of a magnitude no physical
        // quantity here reaches (1e300 m, 2^62 slots), with the field as written.
        // (The seed may be any u64, which TOML's i64 cannot hold: it is not checked here.)
        let unseeded = Scene {
            seed: 0,
            ..self.clone()
        };
        let tree = toml::Value::try_from(&unseeded).map_err(|e| SceneError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        check_numbers(&tree, "", path)?;
        if let Some(name) = &self.name {
            // Output files are named after it, inside --out: a path would write elsewhere.
            let plain = !name.is_empty()
                && name != "."
                && name != ".."
                && !name.contains(['/', '\\', '\0'])
                && name.len() <= 200;
            if !plain {
                return Err(SceneError::Invalid {
                    path: path.to_owned(),
                    field: "name".into(),
                    value: format!("{name:?}"),
                    requirement: "a file name (no `/`, `\\`, `..`; at most 200 bytes), not a path",
                });
            }
        }
        Ok(())
    }

    /// At least one step, and not absurdly many.
    pub(super) fn check_steps(&self, path: &Path) -> Result<(), SceneError> {
        // dt, duration, substeps, lengths and limits are range types, checked as they are read;
        // what is left are the checks across fields.
        let steps = self.duration.get() / self.dt.get();
        if steps < 1.0 {
            return Err(SceneError::Invalid {
                path: path.to_owned(),
                field: "duration".into(),
                value: format!(
                    "{} s (dt = {} s)",
                    number_text(self.duration.get()),
                    number_text(self.dt.get())
                ),
                requirement: "at least one step: duration ≥ dt",
            });
        }
        if steps > MAX_STEPS {
            return Err(SceneError::Invalid {
                path: path.to_owned(),
                field: "duration / dt".into(),
                value: format!("{} steps", number_text(steps)),
                requirement: "at most 1e10 steps",
            });
        }
        Ok(())
    }

    /// Gravity and the robot's lists and vectors.
    fn check_robot(&self, path: &Path) -> Result<(), SceneError> {
        let fields = Fields::new(path);
        let g = Vector3::from(self.gravity).norm();
        fields.within("gravity", g, 0.0, 100.0, "a vector of at most 100 m/s²")?;
        fields.within(
            "robot.instrument_radius",
            self.robot.instrument_radius.get(),
            0.0,
            0.05,
            "a shaft radius of at most 0.05 m",
        )?;
        if Vector3::from(self.robot.instrument_axis).norm() == 0.0 {
            return Err(fields.bad("robot.instrument_axis", 0.0, "a non-zero vector"));
        }
        if let Some(l) = &self.robot.torque_limits
            && l.len() != self.robot.actuated.len()
        {
            return Err(fields.bad(
                "robot.torque_limits",
                l.len() as f64,
                "one per actuated joint",
            ));
        }
        for (field, values) in [
            ("robot.wrist_damping", &self.robot.wrist_damping),
            ("robot.wrist_friction", &self.robot.wrist_friction),
        ] {
            if let Some(d) = values
                && d.len() != self.robot.wrist.len()
            {
                return Err(fields.bad(field, d.len() as f64, "one per wrist joint"));
            }
        }
        Ok(())
    }

    /// The skin, the incision's motion, the body wall and the controller.
    fn check_models(&self, path: &Path) -> Result<(), SceneError> {
        let fields = Fields::new(path);
        let n = Vector3::from(self.incision.skin_normal);
        if !(n.norm() > 0.0) || !n.iter().all(|v| v.is_finite()) {
            return Err(fields.bad("incision.skin_normal", n.norm(), "a finite non-zero vector"));
        }
        self.incision.motion.validate().map_err(|e| match e {
            // Named as a field of the motion's table, said once.
            crate::motion::MotionError::Invalid {
                field,
                value,
                requirement,
            } => SceneError::Invalid {
                path: path.to_owned(),
                field: format!("incision.motion.{field}"),
                value: number_text(value),
                requirement,
            },
        })?;
        self.body_wall
            .validate()
            .map_err(|(field, e)| SceneError::Invalid {
                path: path.to_owned(),
                field,
                value: number_text(e.value),
                requirement: e.requirement,
            })?;
        self.controller.validate(&fields)?;
        Ok(())
    }

    /// The start pose and the virtual wall.
    fn check_parts(&self, path: &Path) -> Result<(), SceneError> {
        let fields = Fields::new(path);
        if let Some(w) = &self.start.wrist_world
            && !w.iter().all(|v| v.is_finite())
        {
            return Err(fields.invalid("start.wrist_world", format!("{w:?}"), "finite"));
        }
        if let Some(w) = &self.virtual_wall {
            w.validate(&fields)?;
        }
        Ok(())
    }

    /// The fixtures: at most 16, each valid, names unique.
    fn check_fixtures(&self, path: &Path) -> Result<(), SceneError> {
        let fields = Fields::new(path);
        if self.fixtures.len() > crate::fixtures::MAX_FIXTURES {
            return Err(fields.invalid(
                "fixtures",
                format!("{} tables", self.fixtures.len()),
                "at most 16 tables",
            ));
        }
        let mut names = BTreeMap::new();
        for (k, f) in self.fixtures.iter().enumerate() {
            f.validate(path, k)?;
            if let Some(first) = names.insert(f.name.as_str(), k) {
                return Err(fields.invalid(
                    &format!("fixtures[{k}].name"),
                    format!("{:?} (as fixtures[{first}])", f.name),
                    "unique among the fixtures",
                ));
            }
        }
        Ok(())
    }

    /// The hand: its section, and what it needs of the rest of the scene.
    fn check_agent(&self, path: &Path) -> Result<(), SceneError> {
        let fields = Fields::new(path);
        if let Some(agent) = &self.agent {
            if matches!(agent, AgentSection::Scripted(_)) && self.virtual_wall.is_none() {
                return Err(fields.invalid(
                    "agent.kind",
                    "\"scripted\"".into(),
                    "used with a [virtual_wall] (the gesture slides over it)",
                ));
            }
            if let AgentSection::Scripted(s) = agent
                && let Some(name) = &s.gesture.surface
                && !self.fixtures.iter().any(|f| &f.name == name)
            {
                let names: Vec<String> = self
                    .fixtures
                    .iter()
                    .map(|f| format!("{:?}", f.name))
                    .collect();
                let known = if names.is_empty() {
                    "the scene has none".to_string()
                } else {
                    format!("the scene's are {}", names.join(", "))
                };
                return Err(fields.invalid(
                    "agent.gesture.surface",
                    format!("{name:?} ({known})"),
                    "the name of one of the scene's [[fixtures]]",
                ));
            }
            agent.validate(&fields, self.dt.get())?;
        }
        Ok(())
    }

    /// Checks `[[expect]]` against the estimators' labels and the scene's parts
    /// ([`CompiledScene::validate_expectations`]).
    pub(super) fn check_expectations(
        &self,
        path: &Path,
        fulcrum_labels: &[String],
        tip_labels: &[String],
    ) -> Result<(), SceneError> {
        let invalid = |index: usize, field: &'static str, value: String, requirement: String| {
            SceneError::Expectation {
                path: path.to_owned(),
                index,
                field,
                value,
                requirement,
            }
        };
        if self.expect.len() > crate::expect::MAX_EXPECTATIONS {
            return Err(SceneError::Invalid {
                path: path.to_owned(),
                field: "expect".into(),
                value: format!("{} tables", self.expect.len()),
                requirement: "at most 1000 tables",
            });
        }
        let offer = crate::expect::Offer {
            fulcrum_labels: fulcrum_labels.to_vec(),
            tip_labels: tip_labels.to_vec(),
            fixture_names: self.fixtures.iter().map(|f| f.name.clone()).collect(),
            virtual_wall: self.virtual_wall.is_some(),
            hand: self.agent.is_some(),
            target: self.controller.target.is_some(),
            duration: self.duration.get(),
        };
        let mut ids = std::collections::BTreeMap::new();
        for (k, e) in self.expect.iter().enumerate() {
            e.validate(&offer)
                .map_err(|x| invalid(k, x.field, x.value, x.requirement))?;
            if let Some(first) = ids.insert(e.id(), k) {
                return Err(invalid(
                    k,
                    "name",
                    format!("{:?}", e.id()),
                    format!(
                        "unique in the scene (expect[{first}] has the same name): give one a `name`"
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Every number under `value` (at dotted path `at`): finite and at most [`MAX_MAGNITUDE`]; the
/// seed may be any 64-bit value.
fn check_numbers(value: &toml::Value, at: &str, path: &Path) -> Result<(), SceneError> {
    let bad = |v: String| SceneError::Invalid {
        path: path.to_owned(),
        field: at.to_owned(),
        value: v,
        requirement: "finite and at most 1e9 in magnitude",
    };
    match value {
        toml::Value::Float(f) if !(f.is_finite() && f.abs() <= MAX_MAGNITUDE) => {
            Err(bad(number_text(*f)))
        }
        toml::Value::Integer(i) if at != "seed" && (*i as f64).abs() > MAX_MAGNITUDE => {
            Err(bad(i.to_string()))
        }
        toml::Value::Table(t) => t.iter().try_for_each(|(k, v)| {
            let child = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            check_numbers(v, &child, path)
        }),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(k, v)| check_numbers(v, &format!("{at}[{k}]"), path)),
        _ => Ok(()),
    }
}
