//! `[[fixtures]]` in the loop: a half-space fixture renders as the paper's wall, a rendered fixture
//! gains no more energy than a sampled spring must, and bad tables are named.

use fulcrum_sim::range::NonNegative;
use fulcrum_sim::scene::{
    ColliderSection, FixtureSection, FixtureShape, Guards, Origin, Role, Scene,
};
use fulcrum_sim::world::World;
use std::path::PathBuf;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name)
}

fn half_space_below_the_incision(depth: f64) -> FixtureSection {
    FixtureSection {
        name: "floor".into(),
        shape: FixtureShape::HalfSpace {
            normal: [0.0, 0.0, 1.0],
        },
        position: [0.0, 0.0, -depth],
        rpy_deg: [0.0; 3],
        relative_to: Origin::Incision,
        role: Role::Forbidden,
        guards: Guards::Tip,
        collider: None,
        band: None,
        stiffness: NonNegative::of(2000.0),
        damping: NonNegative::of(0.0),
        tip: "ekf+refined".into(),
        lever_fulcrum: "ekf+refined".into(),
        min_lever_arm: fulcrum_sim::range::Positive::of(0.02),
        mesh: None,
    }
}

#[test]
fn a_half_space_fixture_renders_as_the_virtual_wall() {
    // The paper's wall task twice: the wall rendered by [virtual_wall], and by a half-space
    // fixture on the same plane (the wall kept at zero stiffness: the hand's gesture still
    // slides over it). parry's projection on the plane and the wall's dot product agree to an
    // ulp, so 6 s of the loop (the warm-up and the start of the slide) stay within 1e-9 m.
    let path = scene_path("haptic-rigid.toml");
    let wall = Scene::load(&path).expect("loads");
    let mut fixture = wall.scene().clone();
    fixture.virtual_wall.as_mut().expect("a wall").stiffness = NonNegative::of(0.0);
    fixture.fixtures = vec![half_space_below_the_incision(0.075)];
    let mut a = World::from_scene(&wall, &path).expect("world");
    let mut b = World::from_scene(&fixture, &path).expect("world");
    let mut touched = 0;
    for _ in 0..6000 {
        let (ra, rb) = (a.step(), b.step());
        let w = ra.wall.expect("a wall report");
        let f = b.fixtures()[0].report();
        assert!(
            (ra.truth.tip_world - rb.truth.tip_world).norm() < 1e-9,
            "t = {}: tips {} and {}",
            ra.t,
            ra.truth.tip_world,
            rb.truth.tip_world
        );
        assert!((w.true_penetration - f.true_penetration).abs() < 1e-9);
        assert!((w.haptic_force_world - f.haptic_force_world).norm() < 1e-6);
        touched += usize::from(w.haptic_force_world.norm() > 0.0);
    }
    assert!(touched > 1000, "the wall acted on {touched} steps only");
}

#[test]
fn a_rendered_fixture_gains_no_more_energy_than_a_sampled_spring_must() {
    // A spring rendered from samples held for a period T makes energy: about (k T / 2) ∫ ṡ² dt
    // over a passage (Colgate & Schenkel's sampled wall), which a physical damper b > K T / 2
    // must take out. Over the subject's slide across haptic-organs.toml's organ, vessel and
    // liver mesh, the work each fixture's rendered wrist force does on the true wrist is
    // measured against that estimate (from the rendered estimate's penetration rate; measured
    // ratios 0.83, 1.16 and 0.53, the plane wall 0.7: bound 2) and against what the controller's
    // 5 N·s/m wrist damping dissipates (0.39 J against at most 0.8 mJ: bound 1 %).
    let path = scene_path("haptic-organs.toml");
    let scene = Scene::load(&path).expect("loads");
    let mut world = World::from_scene(&scene, &path).expect("world");
    let (dt, damping) = (world.dt(), scene.controller.damping.get());
    let n = world.fixtures().len();
    let mut work = vec![0.0; n];
    let mut sampled = vec![0.0; n];
    let mut previous = vec![None::<f64>; n];
    let mut dissipated = 0.0;
    let mut wrist = world.step().truth.wrist_world;
    loop {
        let r = world.step();
        let moved = r.truth.wrist_world - wrist;
        wrist = r.truth.wrist_world;
        dissipated += damping * moved.norm_squared() / dt;
        for (k, f) in world.fixtures().iter().enumerate() {
            let report = f.report();
            work[k] += report.haptic_force_world.dot(&moved);
            let s = report.estimated_penetration;
            if let (Some(s), Some(p)) = (s, previous[k])
                && s.max(p) > 0.0
            {
                let rate = (s - p) / dt;
                sampled[k] += f.law().stiffness * dt / 2.0 * rate * rate * dt;
            }
            previous[k] = s;
        }
        if r.hand.and_then(|h| h.stop).is_some() || r.step as f64 * dt >= scene.duration.get() {
            break;
        }
    }
    for (k, f) in world.fixtures().iter().enumerate() {
        eprintln!(
            "{}: work {:.3e} J, sampled spring {:.3e} J (ratio {:.2}), dissipated {:.3} J",
            f.name(),
            work[k],
            sampled[k],
            work[k] / sampled[k],
            dissipated
        );
        assert!(sampled[k] > 0.0, "{}: the tip never entered it", f.name());
        assert!(
            work[k] <= 2.0 * sampled[k],
            "{}: the rendering did {} J of work, a sampled spring {} J",
            f.name(),
            work[k],
            sampled[k]
        );
        assert!(
            work[k] <= 0.01 * dissipated,
            "{}: {} J made against {} J dissipated",
            f.name(),
            work[k],
            dissipated
        );
    }
}

#[test]
fn bad_fixture_tables_are_named_with_their_field() {
    let path = scene_path("haptic-organs.toml");
    let scene = Scene::load(&path).expect("loads");
    let error = |change: &dyn Fn(&mut Scene)| {
        let mut s = scene.scene().clone();
        change(&mut s);
        World::from_scene(&s, &path)
            .err()
            .expect("refused")
            .to_string()
    };
    let e = error(&|s| s.fixtures[1].name = "organ".into());
    assert!(
        e.contains("fixtures[1].name") && e.contains("fixtures[0]"),
        "{e}"
    );
    let e = error(&|s| s.fixtures[0].name = "liver/left".into());
    assert!(
        e.contains("fixtures[0].name") && e.contains("liver/left"),
        "{e}"
    );
    let e = error(&|s| s.fixtures[0].band = Some(NonNegative::of(0.001)));
    assert!(e.contains("fixtures[0].band") && e.contains("guide"), "{e}");
    let e = error(&|s| s.fixtures[1].tip = "kalman".into());
    assert!(e.contains("fixtures[1].tip") && e.contains("kalman"), "{e}");
    let e = error(&|s| s.fixtures[0].lever_fulcrum = "raw".into());
    assert!(e.contains("fixtures[0].lever_fulcrum"), "{e}");
    let e = error(&|s| {
        s.fixtures[0].shape = FixtureShape::HalfSpace {
            normal: [0.0, 0.0, 0.0],
        }
    });
    assert!(e.contains("fixtures[0].shape.normal"), "{e}");
    let e = error(&|s| s.fixtures[0].shape = FixtureShape::Ball { radius: -0.03 });
    assert!(e.contains("fixtures[0].shape.radius = -0.03"), "{e}");
    let e = error(&|s| {
        s.fixtures[1].shape = FixtureShape::Cuboid {
            half_extents: [0.01, f64::NAN, 0.01],
        }
    });
    assert!(e.contains("fixtures[1].shape.half_extents[1]"), "{e}");
    let e = error(&|s| {
        let one = s.fixtures[0].clone();
        s.fixtures = (0..17)
            .map(|k| FixtureSection {
                name: format!("f{k}"),
                ..one.clone()
            })
            .collect();
    });
    assert!(e.contains("fixtures") && e.contains("17"), "{e}");
    let e = error(&|s| {
        s.fixtures[0].role = Role::Guide;
        s.fixtures[0].guards = Guards::Shaft;
    });
    assert!(
        e.contains("fixtures[0].guards") && e.contains("guide"),
        "{e}"
    );
    let e = error(&|s| s.robot.instrument_radius = fulcrum_sim::range::Positive::of(0.2));
    assert!(e.contains("robot.instrument_radius = 0.2"), "{e}");
    let e = error(&|s| s.fixtures[0].position = [1e300, 0.0, 0.0]);
    assert!(e.contains("fixtures") && e.contains("position"), "{e}");
}

#[test]
fn fixture_tables_parse_with_their_defaults_and_refuse_unknown_keys() {
    let path = scene_path("haptic-organs.toml");
    let text = std::fs::read_to_string(&path).expect("reads");
    let scene = Scene::parse(&text, &path).expect("parses");
    assert_eq!(scene.fixtures.len(), 3);
    let vessel = &scene.fixtures[1];
    assert_eq!(vessel.role, Role::Forbidden);
    assert_eq!(vessel.relative_to, Origin::Incision);
    assert_eq!(vessel.tip, "ekf+refined");
    let wrong = text.replace(
        "shape = { kind = \"ball\", radius = 0.03 }",
        "shape = { kind = \"ball\", radius = 0.03, height = 1.0 }",
    );
    let e = Scene::parse(&wrong, &path)
        .expect_err("unknown key")
        .to_string();
    assert!(e.contains("height"), "{e}");
    let wrong = text.replace("kind = \"ball\"", "kind = \"torus\"");
    let e = Scene::parse(&wrong, &path)
        .expect_err("unknown kind")
        .to_string();
    assert!(e.contains("torus"), "{e}");
    let wrong = text.replace("rpy_deg = [0.0, 90.0, 0.0]", "rpy_deg = [0.0, nan, 0.0]");
    let e = Scene::parse(&wrong, &path)
        .and_then(|s| s.compile(&path))
        .expect_err("a NaN angle")
        .to_string();
    assert!(e.contains("rpy_deg"), "{e}");
}

#[test]
fn a_gesture_follows_a_fixture_the_scene_names() {
    let path = scene_path("haptic-ball.toml");
    let scene = Scene::load(&path).expect("loads");
    let mut bad = scene.scene().clone();
    let Some(fulcrum_sim::scene::AgentSection::Scripted(s)) = &mut bad.agent else {
        panic!("a scripted hand")
    };
    s.gesture.surface = Some("liver".into());
    let e = bad
        .clone()
        .compile(&path)
        .expect_err("no such fixture")
        .to_string();
    assert!(
        e.contains("agent.gesture.surface") && e.contains("\"liver\"") && e.contains("\"ball\""),
        "{e}"
    );
    bad.fixtures.clear();
    let e = bad.compile(&path).expect_err("no fixture").to_string();
    assert!(e.contains("has none"), "{e}");
}

#[test]
fn a_shaft_guard_below_a_plane_is_the_tip_guard_deeper_by_the_radius() {
    // A straight shaft from the fulcrum (above the plane) to the tip reaches deepest into a
    // half-space at its end ball: the shaft guard's penetration is the tip guard's plus the
    // radius, estimated (segment from the lever's fulcrum estimate to the tip estimate) and
    // true (incision to true tip), on every step of the slide. Both at zero stiffness, so the
    // two fixtures change nothing and are compared on one run.
    let path = scene_path("haptic-rigid.toml");
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    let r = scene.robot.instrument_radius.get();
    let mut tip = half_space_below_the_incision(0.075);
    tip.stiffness = NonNegative::of(0.0);
    let shaft = FixtureSection {
        name: "floor-shaft".into(),
        guards: Guards::Shaft,
        ..tip.clone()
    };
    scene.fixtures = vec![tip, shaft];
    let mut world = World::from_scene(&scene, &path).expect("world");
    let mut compared = 0;
    for _ in 0..6000 {
        world.step();
        let [t, s] = [0, 1].map(|k| *world.fixtures()[k].report());
        assert!(
            (s.true_penetration - (t.true_penetration + r)).abs() < 1e-9,
            "true: shaft {} tip {}",
            s.true_penetration,
            t.true_penetration
        );
        if let (Some(pt), Some(ps)) = (t.estimated_penetration, s.estimated_penetration) {
            assert!(
                (ps - (pt + r)).abs() < 1e-9,
                "estimated: shaft {ps} tip {pt}"
            );
            let point = world.fixtures()[1]
                .last_shaft_point()
                .expect("a shaft point");
            assert!(point.z.is_finite());
            compared += 1;
        }
    }
    assert!(compared > 5000, "only {compared} steps had estimates");
}

#[test]
fn a_shaft_guard_pushes_where_the_shaft_touches_through_its_lever() {
    // A vessel (a capsule across the shaft's path, 4 cm below the incision) that the tip
    // passes: a tip guard never feels it once the tip is beyond it, a shaft guard does, at the
    // depth of the contact, not at the tip. The wrist force is that of a force at the contact's
    // distance from the wrist: compared with the lever rule applied by hand.
    let path = scene_path("haptic-rigid.toml");
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    // The wall at zero stiffness (the hand's gesture needs one), the vessel alone renders.
    scene.virtual_wall.as_mut().expect("a wall").stiffness = NonNegative::of(0.0);
    let mut vessel = half_space_below_the_incision(0.0);
    vessel.name = "vessel".into();
    vessel.guards = Guards::Shaft;
    // Along y, 4 cm down, its axis 3.5 mm from the shaft's start line: the 2.5 mm shaft is
    // 3.5 mm into its 4 mm radius.
    vessel.shape = FixtureShape::Capsule {
        half_height: 0.05,
        radius: 0.004,
    };
    vessel.rpy_deg = [90.0, 0.0, 0.0];
    let mut world = World::from_scene(&scene, &path).expect("world");
    world.step();
    let t = *world.truth();
    let below = t.incision_world + t.dir_world.into_inner() * 0.04;
    let side = t.dir_world.cross(&nalgebra::Vector3::y()).normalize();
    vessel.position = (below - t.incision_world + side * 0.0035).into();
    scene.fixtures = vec![vessel];
    let mut world = World::from_scene(&scene, &path).expect("world");
    let mut felt = 0;
    // What the render of a step sees: the wrist measured and the fulcrum estimated by the last.
    let mut before = None;
    for _ in 0..500 {
        let fulcrum = world
            .estimators()
            .outputs()
            .iter()
            .find(|o| o.label == "ekf+refined")
            .and_then(|o| o.fulcrum_world);
        let r = world.step();
        let seen = before.zip(fulcrum);
        before = Some(nalgebra::Point3::from(r.sample.p_world));
        let f = &world.fixtures()[0];
        let report = *f.report();
        let (Some(depth), Some(point), Some((wrist, fulcrum))) =
            (report.estimated_penetration, f.last_shaft_point(), seen)
        else {
            continue;
        };
        if depth <= 0.0 {
            continue;
        }
        let arm = (point - wrist).dot(&(fulcrum - wrist).normalize());
        let by_hand = fulcrum_sim::haptics::wrist_force_through_lever(
            &report.tip_force_world,
            &wrist,
            &fulcrum,
            arm,
            0.02,
        )
        .expect("a lever");
        assert!(
            (by_hand - report.haptic_force_world).norm() < 1e-9,
            "{by_hand} vs {}",
            report.haptic_force_world
        );
        // The contact is at the vessel's depth (4 cm below the incision, within the few mm the
        // shaft moves), above the tip.
        let vessel_arm = 0.4 - t.insertion_depth() + 0.04;
        assert!(
            (arm - vessel_arm).abs() < 0.005 && arm < 0.4 - 0.01,
            "the force acts at {arm} m from the wrist, the vessel is at {vessel_arm} m"
        );
        felt += 1;
    }
    assert!(felt > 100, "the shaft guard pushed on only {felt} steps");
}

#[test]
fn a_collider_pushes_the_true_instrument_and_gains_no_energy() {
    // The instrument held still, no gravity, no controller; a ball collider (k = 2000 N/m, no
    // damping) placed so that the true shaft starts 1 mm into it, at mid-depth below the
    // incision: the contact pushes the shaft out, the body wall catches it, and the energy
    // (kinetic + body wall + the contact's ½ k s²) may not rise above its start (measured: the
    // peak is the start value; an explicit penalty held over a 1 ms substep could gain a
    // little, f32 physics slack 1e-6 of E0).
    let path = scene_path("circle.toml");
    let mut s = Scene::load(&path).expect("loads").into_scene();
    let circle = s.controller.target.take().expect("a target");
    s.controller.target = Some(fulcrum_sim::motion::WristCircle {
        holds: vec![[0.0, 1e9]],
        ..circle
    });
    s.gravity = [0.0; 3];
    s.controller.stiffness = NonNegative::of(0.0);
    s.controller.damping = NonNegative::of(0.0);
    s.controller.gravity_compensation = false;
    s.body_wall.axial_friction = None;
    let world = World::from_scene(&s, &path).expect("world");
    let t = *world.truth();
    let r = s.robot.instrument_radius.get();
    let radius = 0.02;
    let side = t.dir_world.cross(&nalgebra::Vector3::x()).normalize();
    let depth = 0.5 * t.insertion_depth();
    let centre = t.incision_world + t.dir_world.into_inner() * depth + side * (radius + r - 0.001);
    let mut ball = half_space_below_the_incision(0.0);
    ball.name = "organ".into();
    ball.shape = FixtureShape::Ball { radius };
    ball.relative_to = Origin::World;
    ball.position = centre.into();
    ball.stiffness = NonNegative::of(0.0);
    ball.collider = Some(ColliderSection {
        stiffness: NonNegative::of(2000.0),
        damping: NonNegative::of(0.0),
    });
    s.fixtures = vec![ball];
    let mut world = World::from_scene(&s, &path).expect("world");
    let e0 = world.energy();
    assert!(
        (e0 - 0.5 * 2000.0 * 0.001f64.powi(2)).abs() < 1e-4,
        "the start energy {e0} J is not the contact's ½ k s² = 1 mJ"
    );
    let mut peak = e0;
    let mut pushed = 0;
    for _ in 0..2000 {
        world.step();
        let e = world.energy();
        assert!(e.is_finite());
        peak = peak.max(e);
        let c = world.fixtures()[0].instrument_contact().expect("a contact");
        if c.force_world.norm() > 0.0 {
            // Pushes the shaft away from the ball's centre.
            assert!((c.point_world - centre).dot(&c.force_world) > 0.0, "{c:?}");
            pushed += 1;
        }
    }
    assert!(pushed > 0, "the collider never pushed");
    assert!(
        peak <= e0 * (1.0 + 1e-6),
        "energy peaked at {peak} J from {e0} J"
    );
    // Pushed out: the shaft ends outside the ball, or barely in.
    let last = world.fixtures()[0].instrument_contact().expect("a contact");
    assert!(last.penetration < 0.0005, "still {} m in", last.penetration);
}
