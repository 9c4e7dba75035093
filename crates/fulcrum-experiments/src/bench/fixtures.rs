//! The fixtures' part of the report: parry3d mesh queries (cold, along the true tip's path,
//! a shaft guard's) and the haptic trial's step with the fixtures against the wall alone.

use super::{BenchOptions, Timing, per_call};
use crate::ExperimentError;
use fulcrum_sim::run::{Flow, Observer, Runner};
use fulcrum_sim::scene::{CompiledScene, Scene};
use fulcrum_sim::world::World;
use nalgebra::Point3;
use std::hint::black_box;
use std::path::Path;

/// A shaft's (top, bottom) points, world frame, m.
type Segment = (Point3<f64>, Point3<f64>);

/// The true tip's path and the shaft's (top, bottom) below the incision on every step of the
/// scene's run, through the one driver (its end rules: the hand's stop, a divergence, the
/// instrument out).
fn tip_and_shaft_paths(
    world: &mut World,
    duration: f64,
) -> Result<(Vec<Point3<f64>>, Vec<Segment>), ExperimentError> {
    struct Paths {
        length: f64,
        tips: Vec<Point3<f64>>,
        shafts: Vec<Segment>,
    }
    impl Observer<ExperimentError> for Paths {
        fn step(
            &mut self,
            r: &fulcrum_sim::world::StepReport,
            _: &World,
        ) -> Result<Flow, ExperimentError> {
            self.tips.push(r.truth.tip_world);
            self.shafts.push(r.truth.shaft_below_incision(self.length));
            Ok(Flow::Continue)
        }
    }
    let mut paths = Paths {
        length: world.arm().instrument_length,
        tips: Vec::new(),
        shafts: Vec::new(),
    };
    let outcome = Runner::for_duration(world, duration).run(world, &mut [&mut paths])?;
    crate::error::check_diverged("the benchmark scene", &outcome, world.dt())?;
    Ok((paths.tips, paths.shafts))
}

/// The fixtures' cost: one query of the largest mesh of the fixtures' scene (a tip sliding
/// over it, near its surface: the 1 kHz loop's case), and the step of the whole haptic trial
/// with the scene's fixtures against the same trial with the wall alone.
pub(super) fn fixtures(
    o: &BenchOptions,
    stage: &mut impl FnMut(&str),
) -> Result<Vec<Timing>, ExperimentError> {
    let load = |path: &Path| -> Result<CompiledScene, ExperimentError> {
        Scene::load(path).map_err(|e| ExperimentError::Scene(e.into()))
    };
    let scene = load(&o.fixture_scene)?;
    let mut out = mesh_timings(o, &scene, &mut *stage)?;
    // Each round runs the whole trial of each scene (to its hand's stop), in turn.
    let wall = load(&o.wall_scene)?;
    stage("physics step, fixtures against the wall alone");
    let trial = |scene: &CompiledScene| -> Result<f64, ExperimentError> {
        let mut world = World::new(scene).map_err(ExperimentError::Scene)?;
        let none: &mut [&mut dyn Observer<ExperimentError>] = &mut [];
        let outcome = Runner::for_duration(&world, scene.duration.get()).run(&mut world, none)?;
        crate::error::check_diverged("the benchmark scene", &outcome, world.dt())?;
        Ok(outcome.wall_clock / outcome.steps.max(1) as f64 * 1e6)
    };
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for _ in 0..o.rounds {
        with.push(trial(&scene)?);
        without.push(trial(&wall)?);
    }
    let ratio: Vec<f64> = with.iter().zip(&without).map(|(a, b)| a / b).collect();
    let label = |s: &Scene, p: &Path| s.name_or(p);
    out.push(Timing::of(
        &format!(
            "physics step, {} ({} fixtures)",
            label(&scene, &o.fixture_scene),
            scene.fixtures.len()
        ),
        "µs",
        with,
    ));
    out.push(Timing::of(
        &format!(
            "physics step, {} (the wall alone)",
            label(&wall, &o.wall_scene)
        ),
        "µs",
        without,
    ));
    out.push(Timing::of("  fixtures' step / the wall's step", "×", ratio).at_most(1.2));
    Ok(out)
}

/// One query of the largest mesh of the fixtures' scene: cold, along the true tip's path over
/// the trial, and a shaft guard's along the shaft's (none without a mesh).
fn mesh_timings(
    o: &BenchOptions,
    scene: &CompiledScene,
    stage: &mut impl FnMut(&str),
) -> Result<Vec<Timing>, ExperimentError> {
    let mut out = Vec::new();
    if let Some(mesh) = scene
        .fixtures
        .iter()
        .filter_map(|f| f.mesh.as_deref())
        .max_by_key(|m| m.triangle_count())
    {
        let triangles = mesh.triangle_count();
        let name = format!("fixture query, {triangles}-triangle mesh");
        stage(&name);
        let fixture = fulcrum_sim::fixtures::Fixture::from_mesh(mesh, &Default::default())
            .map_err(|e| ExperimentError::param("--fixture-scene", e.to_string(), "a mesh"))?;
        let points = points_near_surface(&fixture, mesh.bounds());
        let mut k = 0;
        let v = per_call(o.rounds, 200_000, || {
            k = (k + 1) % points.len();
            black_box(fixture.contact(black_box(&points[k])));
        });
        out.push(Timing::of(
            &format!("{name}, ±1 cm, cold"),
            "µs",
            v.iter().map(|s| s * 1e6).collect(),
        ));
        // As the loop queries it: the true tip's path over the trial (the subject's warm-up,
        // then the slide across it), each query near the last one's nearest point.
        let index = scene
            .fixtures
            .iter()
            .position(|f| {
                f.mesh
                    .as_ref()
                    .is_some_and(|m| m.triangle_count() == triangles)
            })
            .unwrap_or_default();
        let mut world = World::new(scene).map_err(ExperimentError::Scene)?;
        let (path, shafts) = tip_and_shaft_paths(&mut world, scene.duration.get())?;
        let placed = world.fixtures()[index].fixture().clone();
        let (mut k, mut near) = (0, None);
        let v = per_call(o.rounds, path.len().max(200_000), || {
            k = (k + 1) % path.len();
            let c = placed.contact_near(black_box(&path[k]), near.as_ref());
            near = c.map(|c| c.surface_world);
        });
        out.push(
            Timing::of(
                &format!("{name}, the tip's path"),
                "µs",
                v.iter().map(|s| s * 1e6).collect(),
            )
            .at_most(1.0),
        );
        // A shaft guard's query on the same path: the capsule of the shaft below the incision
        // against the mesh (parry's contact, no hint).
        let radius = scene.robot.instrument_radius.get();
        let mut k = 0;
        let v = per_call(o.rounds, shafts.len().max(20_000), || {
            k = (k + 1) % shafts.len();
            let (top, bottom) = &shafts[k];
            black_box(placed.shaft_contact(black_box(top), black_box(bottom), radius));
        });
        out.push(Timing::of(
            &format!("{name}, the shaft's path (a shaft guard)"),
            "µs",
            v.iter().map(|s| s * 1e6).collect(),
        ));
    }
    Ok(out)
}

/// 1 000 points on a lissajous over a mesh's box (`lo`, `hi`), from 1 cm inside to 1 cm
/// outside its surface along the ray from its centre (the tip's path over an organ).
fn points_near_surface(
    fixture: &fulcrum_sim::fixtures::Fixture,
    (lo, hi): (Point3<f64>, Point3<f64>),
) -> Vec<Point3<f64>> {
    let centre = nalgebra::center(&lo, &hi);
    (0..1000)
        .map(|k| {
            let t = k as f64 * 1e-3 * std::f64::consts::TAU;
            let d = nalgebra::Vector3::new(t.cos(), (2.0 * t).sin(), 0.6 + 0.3 * (3.0 * t).sin());
            let on = fixture
                .contact(&(centre + d.normalize().component_mul(&(hi - lo)) * 2.0))
                .map_or(centre, |c| c.surface_world);
            on + (on - centre).normalize() * 0.01 * (5.0 * t).sin()
        })
        .collect()
}
