//! Mesh fixtures from files: the committed anatomy meshes read closed, inside is inside at the
//! distances their geometry gives, and a bad file is refused with the file and the problem.

use fulcrum_sim::fixtures::{Fixture, MeshSolid};
use fulcrum_sim::scene::Scene;
use nalgebra::{Isometry3, Point3};
use std::path::{Path, PathBuf};

fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/meshes")
        .join(name)
}

fn penetration(f: &Fixture, p: [f64; 3]) -> f64 {
    f.contact(&Point3::from(p)).expect("finite").penetration
}

/// A unit cube's corners and its 12 triangles, counter-clockwise seen from outside (0-based).
const CUBE_VERTICES: [[f64; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [1.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 0.0, 1.0],
    [1.0, 1.0, 1.0],
    [0.0, 1.0, 1.0],
];
const CUBE_TRIANGLES: [[u32; 3]; 12] = [
    [0, 2, 1],
    [0, 3, 2],
    [4, 5, 6],
    [4, 6, 7],
    [0, 1, 5],
    [0, 5, 4],
    [3, 7, 6],
    [3, 6, 2],
    [0, 4, 7],
    [0, 7, 3],
    [1, 2, 6],
    [1, 6, 5],
];

fn obj(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> String {
    let mut s = String::from("# a test mesh\n");
    for v in vertices {
        s += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    for t in triangles {
        s += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s
}

/// A binary STL whose header says `count` triangles, with these triangles (normals zero).
fn binary_stl(vertices: &[[f64; 3]], triangles: &[[u32; 3]], count: u32) -> Vec<u8> {
    let mut b = vec![b' '; 80];
    b.extend(count.to_le_bytes());
    for t in triangles {
        b.extend([0f32; 3].iter().flat_map(|x| x.to_le_bytes()));
        for &k in t {
            b.extend(
                vertices[k as usize]
                    .iter()
                    .flat_map(|&x| (x as f32).to_le_bytes()),
            );
        }
        b.extend([0u8; 2]);
    }
    b
}

fn ascii_stl(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> String {
    let mut s = String::from("solid cube\n");
    for t in triangles {
        s += "facet normal 0 0 0\nouter loop\n";
        for &k in t {
            let v = vertices[k as usize];
            s += &format!("vertex {} {} {}\n", v[0], v[1], v[2]);
        }
        s += "endloop\nendfacet\n";
    }
    s + "endsolid cube\n"
}

#[test]
fn the_committed_meshes_are_closed_and_inside_is_inside() {
    let at_origin = Isometry3::identity();
    // The liver: an ellipsoid of semi-axes 8, 5, 3.5 cm scaled by its lobe, dent and ripple
    // (make_meshes.py). Its centre is inside by about its smallest semi-axis, the hilum's dent
    // (×0.91 at the lower pole) making it 3.3 cm, within a millimetre of tessellation; 30 cm out
    // along x it is outside by 30 cm less its x semi-axis, 8.5 cm with the lobe there.
    let liver = MeshSolid::read(&asset("liver.obj"), 1.0, false).expect("liver.obj");
    assert_eq!(liver.triangle_count(), 10_000);
    let f = Fixture::from_mesh(&liver, &at_origin).expect("placed");
    let centre = penetration(&f, [0.0; 3]);
    assert!((0.030..0.037).contains(&centre), "{centre}");
    let out = penetration(&f, [0.3, 0.0, 0.0]);
    assert!((out + 0.3 - 0.0853).abs() < 1e-3, "{out}");
    // Its convex hull holds it: deeper at the centre, still outside far away.
    let hull = MeshSolid::read(&asset("liver.obj"), 1.0, true).expect("hull");
    let h = Fixture::from_mesh(&hull, &at_origin).expect("placed");
    assert!(penetration(&h, [0.0; 3]) >= centre - 1e-12);
    assert!(penetration(&h, [0.3, 0.0, 0.0]) < 0.0);

    // The vessel: a 3 mm tube through the spline's middle knot (0, −1, 0.6) cm; a 16-gon's
    // flats are 3 cos(π/16) = 2.94 mm from its axis. 3 cm to the side it is outside by 27 mm
    // (the tube runs along x there).
    let vessel = MeshSolid::read(&asset("vessel.stl"), 1.0, false).expect("vessel.stl");
    assert_eq!(vessel.triangle_count(), 3_072);
    let f = Fixture::from_mesh(&vessel, &at_origin).expect("placed");
    let axis = penetration(&f, [0.0, -0.01, 0.006]);
    assert!((0.00290..=0.00301).contains(&axis), "{axis}");
    let beside = penetration(&f, [0.0, 0.02, 0.006]);
    assert!(beside < -0.02 && beside > -0.03, "{beside}");

    // The dome: a shell between half-ellipsoids of heights 10 and 11 cm. At the pole, 10.5 cm up,
    // the point is in the wall by 5 mm; the cavity below (5 cm up) and the room above (20 cm)
    // are outside by 5 and 9 cm.
    let dome = MeshSolid::read(&asset("dome.obj"), 1.0, false).expect("dome.obj");
    assert_eq!(dome.triangle_count(), 6_144);
    let f = Fixture::from_mesh(&dome, &at_origin).expect("placed");
    for (p, expected) in [(0.105, 0.005), (0.05, -0.05), (0.2, -0.09)] {
        let s = penetration(&f, [0.0, 0.0, p]);
        assert!((s - expected).abs() < 2e-4, "z = {p}: {s}, not {expected}");
    }
}

#[test]
fn a_cube_reads_the_same_from_obj_binary_stl_and_ascii_stl_at_its_scale() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let files = [
        (
            "cube.obj",
            obj(&CUBE_VERTICES, &CUBE_TRIANGLES).into_bytes(),
        ),
        ("cube.stl", binary_stl(&CUBE_VERTICES, &CUBE_TRIANGLES, 12)),
        (
            "cube-ascii.STL",
            ascii_stl(&CUBE_VERTICES, &CUBE_TRIANGLES).into_bytes(),
        ),
    ];
    // A 10 cm cube in file units of decimetres (scale 0.1 m per unit), placed 1 m up: its
    // centre is inside by 5 cm, a point 2 cm above its top face outside by 2 cm, closed form.
    let pose = Isometry3::translation(0.0, 0.0, 1.0);
    for (name, bytes) in files {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).expect("written");
        let solid = MeshSolid::read(&path, 0.1, false).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(solid.triangle_count(), 12, "{name}");
        let f = Fixture::from_mesh(&solid, &pose).expect("placed");
        let centre = f.contact(&Point3::new(0.05, 0.05, 1.05)).expect("finite");
        assert!(
            (centre.penetration - 0.05).abs() < 1e-7,
            "{name}: {centre:?}"
        );
        let above = f.contact(&Point3::new(0.03, 0.04, 1.12)).expect("finite");
        assert!((above.penetration + 0.02).abs() < 1e-7, "{name}: {above:?}");
        assert!(
            (above.normal_world.z - 1.0).abs() < 1e-9,
            "{name}: {above:?}"
        );
    }
}

/// `haptic-organs.toml` with its organ made the mesh `file` (written into a temp folder beside
/// the scene), read as a scene is: the error's text, or None.
fn scene_with_mesh(file: &str, bytes: Option<&[u8]>, shape_extra: &str) -> Option<String> {
    let dir = tempfile::tempdir().expect("a temp dir");
    let original =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/haptic-organs.toml");
    // The scene's own liver from where it is (the scene is read from the temp folder).
    let text = std::fs::read_to_string(original).expect("reads").replace(
        "file = \"../assets/meshes/liver.obj\"",
        &format!("file = {:?}", asset("liver.obj").display().to_string()),
    );
    let text = text.replace(
        "shape = { kind = \"ball\", radius = 0.03 }",
        &format!("shape = {{ kind = \"trimesh\", file = \"{file}\"{shape_extra} }}"),
    );
    let path = dir.path().join("scene.toml");
    if let Some(bytes) = bytes {
        std::fs::write(dir.path().join(file), bytes).expect("written");
    }
    let mut scene = Scene::parse(&text, &path).expect("parses");
    scene.resolve_files(&path).err().map(|e| {
        let e = e.to_string();
        // Every message names the scene, the fixture's field and the mesh file.
        assert!(e.contains(&path.display().to_string()), "{e}");
        assert!(e.contains("fixtures[0].shape"), "{e}");
        e
    })
}

fn refused(file: &str, bytes: Option<&[u8]>, problem: &str) {
    let e = scene_with_mesh(file, bytes, "").unwrap_or_else(|| panic!("{file} was read"));
    assert!(e.contains(file) && e.contains(problem), "{file}: {e}");
}

#[test]
fn bad_mesh_files_are_refused_with_the_file_and_the_problem() {
    let cube = obj(&CUBE_VERTICES, &CUBE_TRIANGLES);
    assert_eq!(
        scene_with_mesh("organ.obj", Some(cube.as_bytes()), ""),
        None
    );
    refused("missing.obj", None, "cannot be read");
    refused(
        "organ.ply",
        Some(cube.as_bytes()),
        "must end in .stl or .obj",
    );
    refused(
        "open.obj",
        Some(obj(&CUBE_VERTICES, &CUBE_TRIANGLES[1..]).as_bytes()),
        "the mesh is open",
    );
    let mut flipped = CUBE_TRIANGLES;
    flipped[3].swap(1, 2);
    refused(
        "flipped.obj",
        Some(obj(&CUBE_VERTICES, &flipped).as_bytes()),
        "not consistently oriented",
    );
    let mut fin = CUBE_TRIANGLES.to_vec();
    fin.extend([[0, 1, 6], [0, 6, 1]]);
    refused(
        "fin.obj",
        Some(obj(&CUBE_VERTICES, &fin).as_bytes()),
        "not manifold",
    );
    let mut flat = CUBE_VERTICES;
    flat[2] = [0.5, 0.0, 0.0]; // on the edge 0–1: triangle 0, [0, 2, 1], has no area
    refused(
        "flat.obj",
        Some(obj(&flat, &CUBE_TRIANGLES).as_bytes()),
        "no area",
    );
    let nan = cube.replacen("v 1 1 1", "v 1 nan 1", 1);
    refused("nan.obj", Some(nan.as_bytes()), "is not finite");
    refused("empty.obj", Some(b"# nothing\n"), "has no triangle");
    refused(
        "beyond.obj",
        Some(format!("{cube}f 1 2 9\n").as_bytes()),
        "not a readable OBJ",
    );
    // Binary STL: a header whose count disagrees with the size, and one claiming 2³² − 1
    // triangles (refused before anything is allocated for them).
    let stl = binary_stl(&CUBE_VERTICES, &CUBE_TRIANGLES, 12);
    refused("cut.stl", Some(&stl[..stl.len() - 7]), "truncated");
    refused(
        "huge.stl",
        Some(&binary_stl(&CUBE_VERTICES, &CUBE_TRIANGLES, u32::MAX)),
        "says it has 4294967295 triangles: at most 1000000",
    );
    refused("short.stl", Some(b"solid"), "too short");
    // Inside out (every triangle reversed), and a closed sheet that encloses nothing.
    let inverted: Vec<[u32; 3]> = CUBE_TRIANGLES.iter().map(|t| [t[0], t[2], t[1]]).collect();
    refused(
        "inverted.obj",
        Some(obj(&CUBE_VERTICES, &inverted).as_bytes()),
        "is inside out",
    );
    refused(
        "sheet.obj",
        Some(obj(&CUBE_VERTICES, &[[0, 1, 2], [0, 2, 1]]).as_bytes()),
        "encloses no volume",
    );
    // A scale that makes the mesh absurd names the scale.
    let e =
        scene_with_mesh("organ.obj", Some(cube.as_bytes()), ", scale = 1e300").expect("refused");
    assert!(e.contains("at scale 1e300") && e.contains("across"), "{e}");
    let e =
        scene_with_mesh("organ.obj", Some(cube.as_bytes()), ", scale = 1e-30").expect("refused");
    assert!(e.contains("at scale 1e-30"), "{e}");
    let e = scene_with_mesh("organ.obj", Some(cube.as_bytes()), ", scale = 0.0").expect("refused");
    assert!(e.contains("fixtures[0].shape.scale = 0"), "{e}");
}

#[test]
fn a_scene_made_from_text_must_read_its_mesh_files() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/haptic-organs.toml");
    let text = std::fs::read_to_string(&path).expect("reads").replace(
        "shape = { kind = \"ball\", radius = 0.03 }",
        "shape = { kind = \"trimesh\", file = \"../assets/meshes/liver.obj\" }",
    );
    let scene = Scene::parse(&text, &path).expect("parses");
    let e = fulcrum_sim::world::World::from_scene(&scene, &path)
        .err()
        .expect("not read")
        .to_string();
    assert!(
        e.contains("fixtures[0].shape.file") && e.contains("not read"),
        "{e}"
    );
    let mut scene = scene;
    scene.resolve_files(&path).expect("the liver reads");
    assert!(fulcrum_sim::world::World::from_scene(&scene, &path).is_ok());
}

#[test]
fn a_query_told_the_last_nearest_point_gives_the_cold_querys_contact() {
    // A random walk of 20 000 steps of up to 2 mm about the liver (from 6 cm inside its box to
    // 4 cm outside), each query told the last one's nearest point, as the loop's fixtures are:
    // the bounded search must find the same nearest triangle, hence the same contact, exactly.
    let liver = MeshSolid::read(&asset("liver.obj"), 1.0, false).expect("liver.obj");
    let pose = Isometry3::translation(0.0, 0.33, -0.107);
    let f = Fixture::from_mesh(&liver, &pose).expect("placed");
    let mut rng = 0x9E3779B97F4A7C15u64;
    let mut uniform = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut p = Point3::new(0.0, 0.33, -0.06);
    let mut near = None;
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..20_000 {
        let step = nalgebra::Vector3::new(uniform(), uniform(), uniform()) * 0.002;
        let next = p + step;
        let local = next - pose.translation.vector;
        if local.x.abs() < 0.13 && local.y.abs() < 0.09 && local.z.abs() < 0.08 {
            p = next;
        }
        let cold = f.contact(&p).expect("finite");
        let told = f.contact_near(&p, near.as_ref()).expect("finite");
        assert_eq!(cold, told, "at {p:?} told {near:?}");
        near = Some(told.surface_world);
        if cold.penetration > 0.0 {
            inside += 1;
        } else {
            outside += 1;
        }
    }
    assert!(
        inside > 1000 && outside > 1000,
        "{inside} inside, {outside} outside"
    );
}

#[test]
fn a_flat_convex_mesh_and_a_file_that_is_not_a_regular_file_are_refused() {
    // The hull of points in a plane has no inside.
    let flat = obj(
        &[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ],
        &[[0, 1, 2], [0, 2, 3]],
    );
    let dir = tempfile::tempdir().expect("a temp dir");
    let path = dir.path().join("flat.obj");
    std::fs::write(&path, flat).expect("written");
    let e = MeshSolid::read(&path, 0.1, true)
        .expect_err("flat")
        .to_string();
    assert!(e.contains("encloses no volume"), "{e}");
    // A FIFO would block the read for ever (and a device never end): refused before it is
    // opened. Made here, in the temp folder.
    let fifo = dir.path().join("organ.obj");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .expect("mkfifo");
    assert!(made.success());
    let e = MeshSolid::read(&fifo, 1.0, false)
        .expect_err("a FIFO")
        .to_string();
    assert!(e.contains("not a regular file"), "{e}");
    let e = MeshSolid::read(dir.path(), 1.0, false)
        .expect_err("a folder")
        .to_string();
    assert!(e.contains("is a folder"), "{e}");
}

/// A unit icosphere subdivided `k` times (20 · 4^k triangles, counter-clockwise from outside).
fn icosphere(k: u32) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| {
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        [p[0] / n, p[1] / n, p[2] / n]
    })
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..k {
        let mut mid = std::collections::HashMap::new();
        let mut at = |a: u32, b: u32, v: &mut Vec<[f64; 3]>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (v[a as usize], v[b as usize]);
                let m = [p[0] + q[0], p[1] + q[1], p[2] + q[2]];
                let n = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
                v.push([m[0] / n, m[1] / n, m[2] / n]);
                (v.len() - 1) as u32
            })
        };
        f = f
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (at(a, b, &mut v), at(b, c, &mut v), at(c, a, &mut v));
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    (v, f)
}

#[test]
fn shaft_queries_over_more_than_a_million_triangles_are_refused() {
    // The red team's scene: closed 100 000-triangle meshes as shaft guards, 16 of them
    // (`check-scene` took 25.6 s, a 1 s run was not done after 120 s). Here 13 spheres of 81 920
    // triangles (1.06 million in all) guarding the shaft: refused, naming the fixture and the
    // bound; the same meshes guarding only the tip cost a point query each and are accepted.
    let dir = tempfile::tempdir().expect("a temp dir");
    let (v, f) = icosphere(6);
    assert_eq!(f.len(), 81_920);
    std::fs::write(
        dir.path().join("ball.stl"),
        binary_stl(&v, &f, f.len() as u32),
    )
    .expect("written");
    let base = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/haptic-wall.toml"),
    )
    .expect("reads")
    .replace(
        "\"../urdf/",
        &format!(
            "\"{}/",
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../urdf")
                .display()
        ),
    );
    let scene = |guards: &str| {
        let mut text = base.clone();
        for k in 0..13 {
            text.push_str(&format!(
                "\n[[fixtures]]\nname = \"ball{k}\"\nshape = {{ kind = \"trimesh\", file = \"ball.stl\", scale = 0.01 }}\nposition = [{}, 0.2, -0.1]\nguards = \"{guards}\"\n",
                0.03 * k as f64
            ));
        }
        let path = dir.path().join(format!("{guards}.toml"));
        std::fs::write(&path, text).expect("written");
        path
    };
    let e = fulcrum_sim::world::World::from_file(&scene("shaft"))
        .err()
        .map(|e| fulcrum_sim::error_chain(&e))
        .expect("refused");
    assert!(
        e.contains("fixtures[12]")
            && e.contains("1064960 triangles")
            && e.contains("at most 1000000"),
        "{e}"
    );
    fulcrum_sim::world::World::from_file(&scene("tip")).expect("tip guards are accepted");
}
