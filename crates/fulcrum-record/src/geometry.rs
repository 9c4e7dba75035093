//! Static geometry of a scene recording: the robot's URDF shapes (boxes, cylinders, spheres,
//! meshes) under each link's entity, the virtual wall's plane, the fixtures' surfaces.

use crate::{entity_name, p32};
use fulcrum_sim::fixtures::FixtureRenderer;
use fulcrum_sim::haptics::VirtualWall;
use fulcrum_sim::robot::{KinematicChain, read_urdf, urdf_rs};
use rerun::RecordingStream;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// The virtual wall: a 50 cm square, 1 mm thick, on its plane.
pub(crate) fn log_virtual_wall(
    rec: &RecordingStream,
    w: &VirtualWall,
) -> Result<(), rerun::RecordingStreamError> {
    log_plane(
        rec,
        "world/virtual_wall",
        &w.point_world,
        &w.normal_world,
        "virtual wall",
    )
}

/// A plane through `point_world` of normal `normal_world` as a 50 cm square, 1 mm thick.
fn log_plane(
    rec: &RecordingStream,
    path: &str,
    point_world: &nalgebra::Point3<f64>,
    normal_world: &nalgebra::Unit<nalgebra::Vector3<f64>>,
    label: &str,
) -> Result<(), rerun::RecordingStreamError> {
    let q = nalgebra::UnitQuaternion::rotation_between(&nalgebra::Vector3::z(), normal_world)
        .unwrap_or_else(|| {
            nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), PI)
        });
    rec.log_static(
        path,
        &rerun::Transform3D::from_translation_rotation(
            p32(point_world),
            rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
        ),
    )?;
    rec.log_static(
        path,
        &rerun::Boxes3D::from_half_sizes([[0.25f32, 0.25, 0.0005]])
            .with_colors([rerun::Color::from_unmultiplied_rgba(80, 160, 220, 90)])
            .with_labels([label]),
    )?;
    Ok(())
}

/// Each `[[fixtures]]` table's surface, in the world frame, under `world/fixtures/<name>/shape`
/// (a half-space as the wall's square).
pub(crate) fn log_fixtures(
    rec: &RecordingStream,
    fixtures: &[FixtureRenderer],
) -> Result<(), rerun::RecordingStreamError> {
    for f in fixtures {
        let path = format!("world/fixtures/{}/shape", entity_name(f.name()));
        if let Some((point, normal)) = f.fixture().half_space_world() {
            log_plane(rec, &path, &point, &normal, f.name())?;
        } else if let Some((vertices, triangles)) = f.fixture().surface_mesh_world() {
            rec.log_static(
                path.as_str(),
                &rerun::Mesh3D::new(vertices.iter().map(p32))
                    .with_triangle_indices(triangles)
                    .with_albedo_factor(rerun::datatypes::Rgba32::from_unmultiplied_rgba(
                        200, 90, 90, 120,
                    )),
            )?;
        }
    }
    Ok(())
}

/// Logs every link's URDF collision shapes under `world/robot/<link>`; returns the link entity
/// paths (`chain.links` order). An unreadable mesh is a warning in the recording.
pub(crate) fn log_robot_shapes(
    rec: &RecordingStream,
    chain: &KinematicChain,
) -> Result<Vec<String>, rerun::RecordingStreamError> {
    let link_paths: Vec<String> = chain
        .links
        .iter()
        .map(|l| format!("world/robot/{}", entity_name(&l.name)))
        .collect();
    if let Ok(robot) = read_urdf(&chain.source) {
        for (path, link) in link_paths.iter().zip(&chain.links) {
            let Some(urdf_link) = robot.links.iter().find(|l| l.name == link.name) else {
                continue;
            };
            for (k, c) in urdf_link.collision.iter().enumerate() {
                log_collision_shape(
                    rec,
                    &chain.source,
                    &link.name,
                    &format!("{path}/shape_{k}"),
                    c,
                )?;
            }
        }
    }

    Ok(link_paths)
}

/// One collision shape `c` of the link `link_name` (of the URDF at `urdf`) under `shape_path`:
/// its pose (with a mesh's scale), then its geometry.
fn log_collision_shape(
    rec: &RecordingStream,
    urdf: &Path,
    link_name: &str,
    shape_path: &str,
    c: &urdf_rs::Collision,
) -> Result<(), rerun::RecordingStreamError> {
    use rerun::external::glam;
    use urdf_rs::Geometry;
    let [x, y, z] = c.origin.xyz.0;
    let [r, p, yw] = c.origin.rpy.0;
    let q = nalgebra::UnitQuaternion::from_euler_angles(r, p, yw);
    let mut pose = rerun::Transform3D::from_translation_rotation(
        [x as f32, y as f32, z as f32],
        rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
    );
    if let Geometry::Mesh { scale: Some(s), .. } = &c.geometry {
        pose = pose.with_scale([s.0[0] as f32, s.0[1] as f32, s.0[2] as f32]);
    }
    rec.log_static(shape_path, &pose)?;
    let grey = rerun::Color::from_rgb(170, 170, 180);
    match &c.geometry {
        Geometry::Mesh { filename, .. } => log_mesh(rec, urdf, link_name, shape_path, filename)?,
        Geometry::Box { size } => rec.log_static(
            shape_path,
            &rerun::Boxes3D::from_half_sizes([glam::Vec3::new(
                size.0[0] as f32 / 2.0,
                size.0[1] as f32 / 2.0,
                size.0[2] as f32 / 2.0,
            )])
            .with_colors([grey]),
        )?,
        Geometry::Cylinder { radius, length } => rec.log_static(
            shape_path,
            &rerun::Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                .with_colors([grey]),
        )?,
        Geometry::Sphere { radius } => rec.log_static(
            shape_path,
            &rerun::Points3D::new([[0.0f32; 3]])
                .with_radii([*radius as f32])
                .with_colors([grey]),
        )?,
        _ => {}
    }
    Ok(())
}

/// A mesh file rerun reads (glTF/GLB, OBJ, STL) under `shape_path`; a missing or unreadable one
/// is a warning in the recording, not a failed run.
fn log_mesh(
    rec: &RecordingStream,
    urdf: &Path,
    link_name: &str,
    shape_path: &str,
    filename: &str,
) -> Result<(), rerun::RecordingStreamError> {
    let found = mesh_path(urdf, filename);
    match found.as_deref().map(rerun::Asset3D::from_file_path) {
        Some(Ok(asset)) => rec.log_static(shape_path, &asset),
        other => {
            let why = match other {
                Some(Err(e)) => e.to_string(),
                _ => "not found".to_string(),
            };
            rec.log_static(
                "warnings",
                &rerun::TextLog::new(format!(
                    "{}: link `{}`: mesh {filename}: {why}",
                    urdf.display(),
                    link_name
                ))
                .with_level(rerun::TextLogLevel::WARN),
            )
        }
    }
}

/// Where a URDF mesh `filename` is on disk: absolute or `file://` paths as they are; relative ones
/// and `package://<package>/rest` against the URDF's folder (and its parent, the usual layout of
/// a robot description package). `None` when no candidate exists.
fn mesh_path(urdf: &Path, filename: &str) -> Option<PathBuf> {
    let dir = urdf.parent().unwrap_or_else(|| Path::new("."));
    let rest = filename.strip_prefix("file://").unwrap_or(filename);
    let candidates: Vec<PathBuf> = match rest.strip_prefix("package://") {
        Some(p) => {
            let inside = p.split_once('/').map_or(p, |(_, r)| r);
            vec![dir.join(inside), dir.join("..").join(inside)]
        }
        None if Path::new(rest).is_absolute() => vec![PathBuf::from(rest)],
        None => vec![dir.join(rest)],
    };
    candidates.into_iter().find(|c| c.is_file())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesh_paths_resolve_relative_package_and_file_urls() {
        let dir = tempfile::tempdir().expect("tmp");
        let urdf = dir.path().join("urdf/robot.urdf");
        std::fs::create_dir_all(dir.path().join("urdf/meshes")).expect("mkdir");
        std::fs::create_dir_all(dir.path().join("meshes")).expect("mkdir");
        let near = dir.path().join("urdf/meshes/a.stl");
        let up = dir.path().join("meshes/b.stl");
        std::fs::write(&near, "solid a\nendsolid a\n").expect("write");
        std::fs::write(&up, "solid b\nendsolid b\n").expect("write");
        assert_eq!(
            mesh_path(&urdf, "meshes/a.stl").as_deref(),
            Some(near.as_path())
        );
        assert_eq!(
            mesh_path(&urdf, "package://robot_description/meshes/a.stl").as_deref(),
            Some(near.as_path())
        );
        let via_parent = mesh_path(&urdf, "package://robot_description/meshes/b.stl")
            .expect("found in the parent");
        assert_eq!(
            via_parent.canonicalize().expect("exists"),
            up.canonicalize().expect("exists")
        );
        let abs = format!("file://{}", up.display());
        assert_eq!(mesh_path(&urdf, &abs).as_deref(), Some(up.as_path()));
        assert_eq!(mesh_path(&urdf, "meshes/missing.stl"), None);
    }
}
