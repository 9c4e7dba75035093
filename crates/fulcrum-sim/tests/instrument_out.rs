//! The instrument can leave the body: the trocar holds the shaft only while it crosses the
//! incision (0 < depth of the crossing below the wrist < the instrument's length). Withdrawn, the
//! body wall exerts nothing and a run ends (with the reason) unless the scene allows re-insertion,
//! when a shaft crossing the incision again within `incision.reinsertion_radius` is taken again.

use fulcrum_sim::run::{Flow, Observer, Runner, StopCause};
use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::{StepInput, StepReport, World};
use nalgebra::{Point3, Vector3};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `scenes/<name>.toml` with the URDF made absolute and `edit` applied, written into `dir`.
fn scene(dir: &Path, name: &str, edit: impl Fn(&mut Scene)) -> PathBuf {
    let path = repo().join(format!("scenes/{name}.toml"));
    let mut s = Scene::load(&path).expect("loads").into_scene();
    s.robot.urdf = repo().join("urdf/achilles.urdf");
    edit(&mut s);
    let out = dir.join(format!("{name}.toml"));
    std::fs::write(&out, toml::to_string(&s).expect("serialises")).expect("writes");
    out
}

fn step_with_force(world: &mut World, force: [f64; 3]) -> StepReport {
    world.step_with(&StepInput {
        hand_force_world: Some(Vector3::from(force)),
        wrist_target_world: None,
    })
}

fn step_to(world: &mut World, target: Point3<f64>) -> StepReport {
    world.step_with(&StepInput {
        hand_force_world: None,
        wrist_target_world: Some(target),
    })
}

/// Keeps the last report the runner showed it.
struct Last(Option<StepReport>);

impl Observer<()> for Last {
    fn step(&mut self, r: &StepReport, _w: &World) -> Result<Flow, ()> {
        self.0 = Some(*r);
        Ok(Flow::Continue)
    }
}

#[test]
fn pulled_out_the_shaft_is_let_go_the_wall_exerts_nothing_and_the_run_ends() {
    // The case: the handle of the haptic-wall scene pulled up with 6 N (and 2.5 N
    // sideways) took the tip 0.55 m above the incision within 7.5 s while the wall still pushed.
    let dir = tempfile::tempdir().expect("tmp");
    // (The scene's scripted hand is replaced by the force given to each step.)
    let p = scene(dir.path(), "haptic-wall", |_| {});
    let mut world = World::from_file(&p).expect("builds");
    let first = step_with_force(&mut world, [0.0, -2.5, 6.0]);
    // It starts 5.5 cm in (the tip 2 cm above the virtual wall, 7.5 cm below the incision).
    assert!(first.inserted && first.insertion_depth > 0.05, "{first:?}");
    let mut out_at = None;
    let mut pushed_while_in = 0.0_f64;
    for _ in 0..7500 {
        let r = step_with_force(&mut world, [0.0, -2.5, 6.0]);
        if r.inserted {
            // Through the incision the depth is within the shaft.
            assert!(r.insertion_depth > 0.0 && r.insertion_depth < 0.4, "{r:?}");
            pushed_while_in = pushed_while_in.max(r.body_wall_force_world.norm());
        } else if out_at.is_none() {
            // The step it leaves on: the tip above the incision (the wall acted during it).
            out_at = Some(r.t);
            assert!(r.insertion_depth <= 0.0, "{r:?}");
        } else {
            // Out: no wall force, no deflection; the tip above the incision.
            assert_eq!(r.body_wall_force_world, Vector3::zeros(), "{r:?}");
            assert_eq!(r.body_wall_deflection, 0.0);
            assert!(r.insertion_depth <= 0.0, "{r:?}");
        }
    }
    let out_at = out_at.expect("the instrument left the body");
    assert!(
        pushed_while_in > 0.0,
        "the wall pushed while the shaft was in it"
    );
    assert!(!world.inserted());
    // The physics' energy holds no wall term once out (kinetic + gravity only: finite).
    assert!(world.energy().is_finite());

    // The same pull from a scene's hand through the runner ends the run on that step, with
    // the reason and the depth (no re-insertion in this scene).
    let csv = dir.path().join("pull.csv");
    std::fs::write(&csv, "t,force_x,force_y,force_z\n0,0,-2.5,6\n30,0,-2.5,6\n").expect("writes");
    let p = scene(dir.path(), "haptic-wall", |s| {
        s.agent = Some(fulcrum_sim::scene::AgentSection::Replay(
            fulcrum_sim::scene::ReplaySection::new(&csv),
        ));
    });
    let mut world = World::from_file(&p).expect("builds");
    let mut seen = Last(None);
    let outcome = Runner::for_duration(&world, 20.0)
        .run::<()>(&mut world, &mut [&mut seen])
        .expect("runs");
    let last = seen.0.expect("steps");
    match outcome.stop {
        StopCause::InstrumentOut {
            step,
            t,
            insertion_depth,
        } => {
            // The step it left on is the run's last, recorded; the withdrawal is the
            // in-loop one above, on the same step (a replayed force is held from t = 0: the
            // same pull on the same physics).
            assert_eq!((step, t), (last.step, last.t));
            assert!(!last.inserted && insertion_depth <= 0.0);
            assert_eq!(t, out_at);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn with_a_reinsertion_radius_the_shaft_is_taken_again_when_it_comes_back_through() {
    let dir = tempfile::tempdir().expect("tmp");
    // The instrument upright above the incision: let go, it hangs from the passive wrist where
    // it was (tilted, it would swing as a pendulum about the wrist, and miss the incision).
    let p = scene(dir.path(), "circle", |s| {
        s.incision.reinsertion_radius = Some(fulcrum_sim::scene::Positive::of(0.01));
        s.start.wrist_world = Some([0.0, 0.0, 0.25]);
    });
    let mut world = World::from_file(&p).expect("builds");
    let wrist0 = world.truth().wrist_world;
    let up = -world.truth().dir_world.into_inner();
    // Back along the shaft by 20 cm over 2 s (the tip 15 cm inside comes 5 cm out), hold, then
    // in again over 2 s to where it started, and hold.
    let mut states = Vec::new();
    for k in 0..6000 {
        let t = k as f64 * 1e-3;
        let s = match t {
            t if t < 2.0 => 0.1 * t,
            t if t < 3.0 => 0.2,
            t if t < 5.0 => 0.2 - 0.1 * (t - 3.0),
            _ => 0.0,
        };
        let r = step_to(&mut world, wrist0 + up * s);
        states.push((
            r.t,
            r.inserted,
            r.insertion_depth,
            r.body_wall_force_world.norm(),
        ));
    }
    let left = states.iter().position(|s| !s.1).expect("left the body");
    let back = left
        + states[left..]
            .iter()
            .position(|s| s.1)
            .expect("taken again");
    assert!(states[left].2 <= 0.0, "{:?}", states[left]);
    assert!(states[left + 1..back].iter().all(|s| s.3 == 0.0));
    // Taken again as the tip comes back through (just below the incision), and held to the end
    // with the wall acting again.
    assert!(
        states[back].2 > 0.0 && states[back].2 < 0.01,
        "{:?}",
        states[back]
    );
    assert!(states[back..].iter().all(|s| s.1), "let go again");
    let end = states.last().expect("steps");
    assert!(end.2 > 0.1 && end.3 > 0.0, "{end:?}");
}

#[test]
fn pushed_in_beyond_its_length_the_shaft_leaves_the_trocar_too() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = scene(dir.path(), "circle", |_| {});
    let mut world = World::from_file(&p).expect("builds");
    let wrist0 = world.truth().wrist_world;
    let down = world.truth().dir_world.into_inner();
    // In along the shaft by 30 cm over 3 s: the wrist (25 cm above the incision) goes below it.
    let mut out = None;
    for k in 0..4000 {
        let s = (k as f64 * 1e-4).min(0.3);
        let r = step_to(&mut world, wrist0 + down * s);
        if !r.inserted {
            out = Some(r);
            break;
        }
    }
    let r = out.expect("the wrist passed the incision");
    assert!(r.insertion_depth >= 0.4, "{r:?}");
    // From the next step on, the wall exerts nothing.
    let next = step_to(&mut world, wrist0 + down * 0.3);
    assert!(!next.inserted);
    assert_eq!(next.body_wall_force_world, Vector3::zeros());
}

/// A hand that swings the handle along an arc about the incision, in the y–z plane, from upright
/// to `end_deg` from the vertical over `seconds`: a stiff pull towards a point on the arc.
struct ArcHand {
    radius: f64,
    end_deg: f64,
    seconds: f64,
}

impl fulcrum_sim::agent::HandAgent for ArcHand {
    fn act(&mut self, p: &fulcrum_sim::agent::Perception) -> fulcrum_sim::agent::HandAction {
        let theta = (p.t / self.seconds).min(1.0) * self.end_deg.to_radians();
        let goal = p.incision_world + Vector3::new(0.0, theta.sin(), theta.cos()) * self.radius;
        fulcrum_sim::agent::HandAction {
            force_world: (goal - p.handle_world) * 600.0 - p.handle_velocity_world * 40.0,
            phase: fulcrum_sim::agent::HandPhase::External,
            stop: None,
        }
    }
}

#[test]
fn turned_over_through_the_incision_the_run_stops_as_the_wrist_enters_the_body() {
    // The bug a default PPO policy found: tilted past 90° about the incision, the wrist went
    // below the skin (z −0.036 m) and the tip came out above it (z +0.345 m) with the shaft still
    // through the trocar, and the run went on. The body is a solid now: the wrist may not enter it.
    let dir = tempfile::tempdir().expect("tmp");
    let p = scene(dir.path(), "haptic-wall", |s| {
        s.virtual_wall = None;
        s.agent = None;
        s.start.wrist_world = Some([0.0, 0.0, 0.25]);
    });
    let scene = Scene::load(&p).expect("loads");
    let hand = ArcHand {
        radius: 0.25,
        end_deg: 130.0,
        seconds: 4.0,
    };
    let mut world = World::builder(&scene)
        .hand(Box::new(hand))
        .build()
        .expect("builds");
    let mut seen = Last(None);
    let outcome = Runner::for_duration(&world, 8.0)
        .run::<()>(&mut world, &mut [&mut seen])
        .expect("runs");
    let last = seen.0.expect("steps");
    match outcome.stop {
        StopCause::InsideBody {
            step,
            t,
            wrist_above_skin,
        } => {
            // The step it entered on is the run's last, recorded; the shaft still crosses the
            // incision (not "instrument out"): the case the trocar's rule alone let through.
            assert_eq!((step, t), (last.step, last.t));
            assert!(wrist_above_skin <= 0.0 && last.wrist_above_skin == wrist_above_skin);
            assert!(last.inserted, "{last:?}");
            assert!(last.insertion_depth > 0.0 && last.insertion_depth < 0.4);
            // Tilted about 90° from the skin's normal, 90° · 4 s / 130° in: the wrist just under
            // the skin (the shaft crosses the compliant wall a fraction of a mm off the incision,
            // so the axis is 89.95° here, not exactly 90°).
            let tilt = (-last.truth.dir_world.z).acos().to_degrees();
            assert!(tilt > 89.0, "{tilt}");
            assert!(
                wrist_above_skin > -0.005,
                "stopped as it entered: {wrist_above_skin}"
            );
            assert!(t > 2.0 && t < 4.5, "{t}");
        }
        other => panic!("{other:?}"),
    }
    assert!(
        outcome
            .stop
            .early_end()
            .is_some_and(|s| s.contains("the wrist entered the body")),
        "{:?}",
        outcome.stop.early_end()
    );
}

#[test]
fn a_tilted_patient_has_its_own_skin_and_a_start_inside_the_body_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    // The skin's normal along +y: the upright start (the wrist straight above the incision) has
    // the wrist on the skin plane, inside the body by the rule: refused, naming the fields.
    let p = scene(dir.path(), "circle", |s| {
        s.incision.skin_normal = [0.0, 1.0, 0.0];
        s.start.wrist_world = Some([0.0, 0.0, 0.25]);
    });
    let e = World::from_file(&p).err().expect("refused").to_string();
    assert!(
        e.contains("incision.skin_normal") && e.contains("outside the body"),
        "{e}"
    );
    // A zero normal is no skin.
    let dir2 = tempfile::tempdir().expect("tmp");
    let p = scene(dir2.path(), "circle", |s| s.incision.skin_normal = [0.0; 3]);
    let e = Scene::load(&p).expect_err("refused").to_string();
    assert!(e.contains("incision.skin_normal"), "{e}");
}
