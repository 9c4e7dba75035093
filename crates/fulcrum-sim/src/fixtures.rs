//! Virtual fixtures of any shape (`[[fixtures]]`): regions the tip must stay out of, or surfaces it
//! must stay on, rendered like the paper's plane wall at an estimated tip through the lever about
//! an estimated fulcrum. A fixture is a parry3d shape at a pose in the world, its solid the
//! region; what the haptics need of it at a point (the tip estimate) is the signed penetration,
//! positive inside, and the normal out of the region at the nearest point of its surface.
//! parry3d's point projection (in f64, `parry3d-f64`; rapier's own parry3d is f32) gives both.
//!
//! The force law, with `s` the penetration, `ṡ` its rate, `k` the stiffness and `b` the damping:
//! a `forbidden` fixture pushes out with `(k s + b ṡ)⁺ n` while `s > 0`; a `guide` holds the tip
//! within `band` of the surface, pushing out with `(k (s − band) + b ṡ)⁺ n` beyond it inside and
//! pulling in with `(k (s + band) + b ṡ)⁻ n` beyond it outside (the damper never reverses the
//! spring). Both are a spring on a potential of the tip's position plus a damper, passive as the
//! plane is.
//!
//! Shapes are given in the fixture's own frame: a capsule's and a cylinder's axis is its z (parry's
//! cylinder is along y: the fixture turns it), a half-space is the side of the plane through the
//! origin opposite its normal, a triangle mesh is closed and oriented (its triangles
//! counter-clockwise seen from outside).

use crate::error::{SceneError, number_text};
use crate::haptics::{
    RenderAt, WallReport, default_min_lever, default_wall_stiffness, default_wall_tip,
};
use crate::range::{NonNegative, Positive};
use fulcrum_estimation::EstimatorBank;
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rot3, Vector};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{SharedShape, TriMeshFlags};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Vertices (m) and triangles (indices into them, counter-clockwise seen from outside).
pub type TriangleMesh = (Vec<Point3<f64>>, Vec<[u32; 3]>);

/// The smallest and largest mesh, across its bounding box's diagonal, m.
pub const MESH_SIZE_M: (f64, f64) = (1e-4, 100.0);

/// The most vertices of a convex mesh's hull (a hull is queried through its support points,
/// in time linear in them).
pub const MAX_HULL_VERTICES: usize = 20_000;

/// The most triangles of a mesh file.
pub const MAX_TRIANGLES: usize = 1_000_000;
/// The largest mesh file read, bytes (an ASCII STL of a million triangles is about 250 MB).
pub const MAX_MESH_BYTES: u64 = 300_000_000;

fn unit_scale() -> f64 {
    1.0
}

/// A fixture's shape, in its own frame (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum FixtureShape {
    /// The side of the plane through the origin opposite `normal` (which points out of it).
    HalfSpace {
        /// Out of the forbidden side.
        normal: [f64; 3],
    },
    /// A ball about the origin.
    Ball {
        /// m.
        radius: f64,
    },
    /// A box about the origin, along the frame's axes.
    Cuboid {
        /// Half the box's size along x, y, z, m.
        half_extents: [f64; 3],
    },
    /// A segment along z from −`half_height` to `half_height`, swept by a ball.
    Capsule {
        /// m.
        half_height: f64,
        /// m.
        radius: f64,
    },
    /// A cylinder along z from −`half_height` to `half_height`.
    Cylinder {
        /// m.
        half_height: f64,
        /// m.
        radius: f64,
    },
    /// A closed, consistently oriented triangle mesh from a file (`.stl`, binary or ASCII, or
    /// `.obj`), relative to the scene file: signed inside and outside.
    Trimesh {
        /// The mesh file, relative to the scene file.
        file: PathBuf,
        /// The file's unit in metres (default: 1; 0.001 for a file in millimetres).
        #[serde(default = "unit_scale")]
        scale: f64,
    },
    /// The convex hull of a mesh file's vertices (any mesh: open, or not oriented).
    ConvexMesh {
        /// The mesh file, relative to the scene file.
        file: PathBuf,
        /// The file's unit in metres (default: 1).
        #[serde(default = "unit_scale")]
        scale: f64,
    },
}

impl FixtureShape {
    /// Every size finite and positive (else the first that is not, named).
    fn check_sizes(&self) -> Result<(), FixtureError> {
        let sizes: Vec<(String, f64)> = match self {
            Self::HalfSpace { .. } => Vec::new(),
            Self::Ball { radius } => vec![("radius".into(), *radius)],
            Self::Cuboid { half_extents } => half_extents
                .iter()
                .enumerate()
                .map(|(k, v)| (format!("half_extents[{k}]"), *v))
                .collect(),
            Self::Capsule {
                half_height,
                radius,
            }
            | Self::Cylinder {
                half_height,
                radius,
            } => vec![
                ("half_height".into(), *half_height),
                ("radius".into(), *radius),
            ],
            Self::Trimesh { scale, .. } | Self::ConvexMesh { scale, .. } => {
                vec![("scale".into(), *scale)]
            }
        };
        match sizes
            .into_iter()
            .find(|(_, v)| !(v.is_finite() && *v > 0.0))
        {
            Some((field, value)) => Err(FixtureError::Size { field, value }),
            None => Ok(()),
        }
    }
}

/// Why a fixture could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FixtureError {
    /// A half-space's normal that is zero or not finite.
    #[error("a half-space's normal must be a finite non-zero vector (it is {0:?})")]
    Normal([f64; 3]),
    /// A size that is not finite and positive.
    #[error("the shape's {field} must be finite and > 0 (it is {value})")]
    Size {
        /// `radius`, `half_height`, `half_extents[k]`.
        field: String,
        /// As given.
        value: f64,
    },
    /// A pose that is not finite.
    #[error("the fixture's pose is not finite")]
    Pose,
    /// A triangle mesh parry3d refused, or one that is not closed and consistently oriented.
    #[error("{0}")]
    Mesh(String),
}

/// Where a point is with respect to a fixture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Depth of the point inside the forbidden region, m: positive inside, minus the distance to
    /// the surface outside.
    pub penetration: f64,
    /// Out of the forbidden region, at the nearest point of the surface.
    pub normal_world: Unit<Vector3<f64>>,
    /// The nearest point of the surface, m.
    pub surface_world: Point3<f64>,
}

/// A fixture's solid: a shape at a pose in the world.
#[derive(Clone)]
pub struct Fixture {
    shape: SharedShape,
    /// The pose parry's shape is queried at (the fixture's pose, turned for a cylinder).
    world_from_shape: Pose,
}

impl std::fmt::Debug for Fixture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fixture")
            .field("shape", &self.shape.shape_type())
            .field("world_from_shape", &self.world_from_shape)
            .finish()
    }
}

fn vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn point3(v: Vector) -> Point3<f64> {
    Point3::new(v.x, v.y, v.z)
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        vector(&iso.translation.vector),
        Rot3::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

impl Fixture {
    /// The triangles of a mesh fixture (`None`: a primitive shape, whose queries cost the same
    /// whatever its size).
    pub fn mesh_triangles(&self) -> Option<usize> {
        self.shape.as_trimesh().map(|m| m.indices().len())
    }

    /// `shape` at `world_from_fixture`.
    pub fn new(
        shape: &FixtureShape,
        world_from_fixture: &Isometry3<f64>,
    ) -> Result<Self, FixtureError> {
        check_pose(world_from_fixture)?;
        shape.check_sizes()?;
        let mut world_from_shape = *world_from_fixture;
        let shape = match shape {
            FixtureShape::HalfSpace { normal } => {
                let n = Vector3::from(*normal);
                let unit = Unit::try_new(n, 1e-12)
                    .filter(|_| n.iter().all(|v| v.is_finite()))
                    .ok_or(FixtureError::Normal(*normal))?;
                SharedShape::halfspace(vector(&unit))
            }
            FixtureShape::Ball { radius } => SharedShape::ball(*radius),
            FixtureShape::Cuboid { half_extents: h } => SharedShape::cuboid(h[0], h[1], h[2]),
            FixtureShape::Capsule {
                half_height,
                radius,
            } => SharedShape::capsule_z(*half_height, *radius),
            FixtureShape::Cylinder {
                half_height,
                radius,
            } => {
                // parry's cylinder is along its y: the fixture's z is parry's y after a quarter
                // turn about x.
                world_from_shape *= UnitQuaternion::from_axis_angle(
                    &Vector3::x_axis(),
                    std::f64::consts::FRAC_PI_2,
                );
                SharedShape::cylinder(*half_height, *radius)
            }
            FixtureShape::Trimesh { file, .. } | FixtureShape::ConvexMesh { file, .. } => {
                return Err(FixtureError::Mesh(format!(
                    "{} is a mesh file: read it with MeshSolid::read (a scene does, in Scene::resolve_files) and place it with Fixture::from_mesh",
                    file.display()
                )));
            }
        };
        Ok(Self {
            shape,
            world_from_shape: pose(&world_from_shape),
        })
    }

    /// `mesh` at `world_from_fixture` (its BVH shared, not built again).
    pub fn from_mesh(
        mesh: &MeshSolid,
        world_from_fixture: &Isometry3<f64>,
    ) -> Result<Self, FixtureError> {
        check_pose(world_from_fixture)?;
        Ok(Self {
            shape: mesh.shape.clone(),
            world_from_shape: pose(world_from_fixture),
        })
    }

    /// A closed triangle mesh (vertices in the fixture's frame, m; triangles counter-clockwise
    /// seen from outside) at `world_from_fixture`. Refused: what parry3d refuses (no triangle,
    /// an index out of range), and a mesh with an edge not shared by exactly two triangles in
    /// opposite directions (open, non-manifold, or inconsistently oriented): inside and outside
    /// would not be defined.
    pub fn closed_mesh(
        vertices: &[Point3<f64>],
        triangles: &[[u32; 3]],
        world_from_fixture: &Isometry3<f64>,
    ) -> Result<Self, FixtureError> {
        Self::from_mesh(
            &MeshSolid::closed(vertices.to_vec(), triangles.to_vec())?,
            world_from_fixture,
        )
    }

    /// The fixture's surface as triangles in the world frame (counter-clockwise seen from
    /// outside), for drawing; `None` for a half-space (see [`Fixture::half_space_world`]).
    pub fn surface_mesh_world(&self) -> Option<TriangleMesh> {
        let s = &self.shape;
        let (vertices, triangles) = if let Some(b) = s.as_ball() {
            b.to_trimesh(32, 16)
        } else if let Some(c) = s.as_cuboid() {
            c.to_trimesh()
        } else if let Some(c) = s.as_capsule() {
            c.to_trimesh(32, 8)
        } else if let Some(c) = s.as_cylinder() {
            c.to_trimesh(32)
        } else if let Some(m) = s.as_trimesh() {
            (m.vertices().to_vec(), m.indices().to_vec())
        } else if let Some(c) = s.as_convex_polyhedron() {
            c.to_trimesh()
        } else {
            return None;
        };
        let world = vertices
            .into_iter()
            .map(|v| point3(self.world_from_shape.transform_point(v)))
            .collect();
        Some((world, triangles))
    }

    /// A half-space fixture's plane: a point of it and its normal out of the region, world frame.
    pub fn half_space_world(&self) -> Option<(Point3<f64>, Unit<Vector3<f64>>)> {
        let h = self.shape.as_halfspace()?;
        let n = self.world_from_shape.rotation * h.normal;
        Some((
            point3(self.world_from_shape.translation),
            Unit::new_normalize(Vector3::new(n.x, n.y, n.z)),
        ))
    }

    /// The first point of the fixture's surface on the ray from `origin_world` along
    /// `direction_world` within `max_distance` m, with the surface's outward normal there
    /// (`None`: no hit, or the origin inside the solid).
    pub fn cast_ray(
        &self,
        origin_world: &Point3<f64>,
        direction_world: &Unit<Vector3<f64>>,
        max_distance: f64,
    ) -> Option<(Point3<f64>, Unit<Vector3<f64>>)> {
        use parry3d_f64::query::Ray;
        let ray = Ray::new(vector(&origin_world.coords), vector(direction_world));
        let hit = self.shape.cast_ray_and_get_normal(
            &self.world_from_shape,
            &ray,
            max_distance,
            false,
        )?;
        let n = hit.normal;
        let normal = Unit::try_new(Vector3::new(n.x, n.y, n.z), 1e-12)?;
        // From inside, the first surface crossed faces away from the ray's origin: not a top.
        if normal.dot(direction_world) >= 0.0 {
            return None;
        }
        Some((point3(ray.point_at(hit.time_of_impact)), normal))
    }

    /// Where `point_world` is with respect to the fixture (`None` for a point that is not
    /// finite).
    pub fn contact(&self, point_world: &Point3<f64>) -> Option<Contact> {
        self.contact_near(point_world, None)
    }

    /// [`Fixture::contact`], told a point of the surface near `point_world` (the nearest point
    /// of the last query, as the tip moves by micrometres a step): the nearest point is no
    /// farther than it, so a mesh's BVH is searched within that distance only. The same
    /// nearest triangle, so the same contact (a point equidistant from two triangles may be
    /// given the other's).
    pub fn contact_near(
        &self,
        point_world: &Point3<f64>,
        surface_near_world: Option<&Point3<f64>>,
    ) -> Option<Contact> {
        if !point_world.coords.iter().all(|v| v.is_finite()) {
            return None;
        }
        let p = vector(&point_world.coords);
        if let (Some(mesh), Some(near)) = (self.shape.as_trimesh(), surface_near_world) {
            // Slack for the rounding of the hint's own projection (m).
            let bound = (point_world - near).norm() * (1.0 + 1e-9) + 1e-12;
            let local = self.world_from_shape.inverse_transform_point(p);
            if bound.is_finite()
                && let Some(projection) =
                    mesh.project_local_point_with_max_dist(local, false, bound)
            {
                let surface = self.world_from_shape.transform_point(projection.point);
                let to_surface = surface - p;
                let distance = to_surface.length();
                let toward = |v: Vector| Unit::try_new(Vector3::new(v.x, v.y, v.z), 1e-15);
                let normal = if projection.is_inside {
                    toward(to_surface)
                } else {
                    toward(-to_surface)
                };
                // On the surface itself the normal is the feature's: the full query gives it.
                if let Some(normal_world) = normal {
                    return Some(Contact {
                        penetration: if projection.is_inside {
                            distance
                        } else {
                            -distance
                        },
                        normal_world,
                        surface_world: point3(surface),
                    });
                }
            }
        }
        let (projection, feature) = self
            .shape
            .project_point_and_get_feature(&self.world_from_shape, p);
        let to_surface = projection.point - p;
        let distance = to_surface.length();
        let surface_world = point3(projection.point);
        let toward = |v: Vector| Unit::try_new(Vector3::new(v.x, v.y, v.z), 1e-15);
        // Out of the region: from the point to the surface when inside, from the surface to the
        // point outside; on the surface itself, the surface's own normal there.
        let normal = if projection.is_inside {
            toward(to_surface)
        } else {
            toward(-to_surface)
        }
        .or_else(|| {
            let local = self
                .world_from_shape
                .inverse_transform_point(projection.point);
            self.shape
                .feature_normal_at_point(projection.subshape, feature, local)
                .and_then(|n| toward(self.world_from_shape.rotation * n))
        })
        .unwrap_or_else(Vector3::z_axis);
        Some(Contact {
            penetration: if projection.is_inside {
                distance
            } else {
                -distance
            },
            normal_world: normal,
            surface_world,
        })
    }

    /// Where a shaft is with respect to the fixture: the capsule swept by a ball of `radius` m
    /// along the segment from `top_world` to `bottom_world` (the instrument below the fulcrum),
    /// its deepest point inside the solid or, outside, its point nearest the surface (`None`
    /// for a segment or radius that is not finite).
    ///
    /// parry's contact between the capsule and a primitive or convex shape (exact); for a
    /// triangle mesh, signed point queries along the axis ([`Fixture::sampled_shaft_contact`]:
    /// the deepest point within 10 µm where it is a single peak near the best sample, the
    /// mesh's inside known everywhere).
    pub fn shaft_contact(
        &self,
        top_world: &Point3<f64>,
        bottom_world: &Point3<f64>,
        radius: f64,
    ) -> Option<ShaftContact> {
        let finite = |p: &Point3<f64>| p.coords.iter().all(|v| v.is_finite());
        if !(finite(top_world) && finite(bottom_world) && radius.is_finite() && radius >= 0.0) {
            return None;
        }
        if self.shape.as_trimesh().is_some() {
            return self.sampled_shaft_contact(top_world, bottom_world, radius);
        }
        self.capsule_contact(top_world, bottom_world, radius)
    }

    /// [`Fixture::shaft_contact`] for a triangle mesh, from signed point queries along the
    /// axis. parry's capsule–mesh contact and distance test triangle after triangle, hundreds of
    /// them for a shaft a few cm from a 10 000-triangle organ (0.8–3 ms a query). The signed
    /// depth of the axis is 1-Lipschitz along it: from the tip up, a sample `d` below the
    /// deepest so far rules out the next `d` m, so the march steps by that (at least `h`,
    /// finding the deepest within `h / 2`; far from the mesh the steps grow geometrically), each
    /// query told the last one's nearest point; a golden-section search about the deepest
    /// sample then refines it. The mesh's inside is known everywhere this way.
    pub fn sampled_shaft_contact(
        &self,
        top_world: &Point3<f64>,
        bottom_world: &Point3<f64>,
        radius: f64,
    ) -> Option<ShaftContact> {
        let axis = bottom_world - top_world;
        let length = axis.norm();
        let h = (2.0 * radius).max(SHAFT_SAMPLE_M);
        // `s`: m up from the tip.
        let at = |s: f64| {
            if length > 0.0 {
                bottom_world - axis * (s / length)
            } else {
                *bottom_world
            }
        };
        let mut near: Option<Point3<f64>> = None;
        let mut query = |s: f64| {
            let c = self.contact_near(&at(s), near.as_ref())?;
            near = Some(c.surface_world);
            Some(c)
        };
        let mut best_s = 0.0;
        let mut best = query(0.0)?;
        let mut s = 0.0;
        let mut samples = 0;
        while s < length && samples < MAX_SHAFT_SAMPLES {
            samples += 1;
            let c = if s == 0.0 { best } else { query(s)? };
            if c.penetration > best.penetration {
                (best_s, best) = (s, c);
            }
            let step = (best.penetration - c.penetration).max(h);
            s = if s < length && s + step >= length {
                length
            } else {
                s + step
            };
            if s == length {
                let c = query(s)?;
                if c.penetration > best.penetration {
                    (best_s, best) = (s, c);
                }
                break;
            }
        }
        // Golden-section search for the deepest point within a step of the best sample.
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut lo, mut hi) = ((best_s - h).max(0.0), (best_s + h).min(length));
        let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
        let (mut ca, mut cb) = (query(a)?, query(b)?);
        for _ in 0..GOLDEN_STEPS {
            for (u, c) in [(a, ca), (b, cb)] {
                if c.penetration > best.penetration {
                    (best_s, best) = (u, c);
                }
            }
            if ca.penetration >= cb.penetration {
                (hi, b, cb) = (b, a, ca);
                a = hi - g * (hi - lo);
                ca = query(a)?;
            } else {
                (lo, a, ca) = (a, b, cb);
                b = lo + g * (hi - lo);
                cb = query(b)?;
            }
        }
        for (u, c) in [(a, ca), (b, cb)] {
            if c.penetration > best.penetration {
                (best_s, best) = (u, c);
            }
        }
        Some(ShaftContact {
            contact: Contact {
                penetration: best.penetration + radius,
                ..best
            },
            shaft_world: at(best_s) - best.normal_world.into_inner() * radius,
        })
    }

    /// parry's contact of the capsule `a_world`–`b_world` (radius m) with the shape: its deepest
    /// point in it, or, apart, its nearest point (`None`: a query parry does not answer).
    fn capsule_contact(
        &self,
        a_world: &Point3<f64>,
        b_world: &Point3<f64>,
        radius: f64,
    ) -> Option<ShaftContact> {
        use parry3d_f64::query::{self, ClosestPoints};
        use parry3d_f64::shape::Capsule;
        let capsule = Capsule::new(vector(&a_world.coords), vector(&b_world.coords), radius);
        let at = Pose::IDENTITY;
        let shape = &*self.shape;
        // The fixture first: parry 0.31.1's contact of a support map with a half-space (the
        // other order) takes their relative pose the wrong way round (a half-space 7.5 cm below
        // the origin was met 7.5 cm above it); this order's is right.
        let d = query::distance(&self.world_from_shape, shape, &at, &capsule)
            .ok()?
            .distance;
        let unit = |v: Vector| Unit::try_new(Vector3::new(v.x, v.y, v.z), 1e-12);
        if d > 0.0 {
            // Apart: the nearest pair (a best-first search of a mesh's BVH, unlike a contact
            // with a prediction, which visits every triangle within it).
            let margin = d * (1.0 + 1e-9) + 1e-12;
            if let Ok(ClosestPoints::WithinMargin(on_fixture, on_shaft)) =
                query::closest_points(&self.world_from_shape, shape, &at, &capsule, margin)
            {
                return Some(ShaftContact {
                    contact: Contact {
                        penetration: -d,
                        normal_world: unit(on_shaft - on_fixture)?,
                        surface_world: point3(on_fixture),
                    },
                    shaft_world: point3(on_shaft),
                });
            }
        }
        let c = query::contact(&self.world_from_shape, shape, &at, &capsule, 1e-12)
            .ok()
            .flatten()?;
        // normal1: out of the fixture, towards the shaft.
        Some(ShaftContact {
            contact: Contact {
                penetration: -c.dist,
                normal_world: unit(c.normal1)?,
                surface_world: point3(c.point1),
            },
            shaft_world: point3(c.point2),
        })
    }
}

/// The closest spacing of a shaft's samples against a triangle mesh, m (at least its
/// diameter).
pub const SHAFT_SAMPLE_M: f64 = 0.004;
/// The most samples of the march (a 40 cm shaft every 4 mm).
pub const MAX_SHAFT_SAMPLES: usize = 100;
/// Golden-section steps about the deepest sample: the bracket of two samples shrinks 0.618¹⁴
/// times, to 10 µm for 5 mm samples.
const GOLDEN_STEPS: usize = 14;

/// Where a shaft is with respect to a fixture ([`Fixture::shaft_contact`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaftContact {
    /// The shaft's surface against the fixture's: penetration (positive inside), the normal out
    /// of the fixture and the fixture's surface point.
    pub contact: Contact,
    /// The point of the shaft's surface deepest in the fixture (outside: nearest it), m.
    pub shaft_world: Point3<f64>,
}

/// The most `[[fixtures]]` tables of a scene (each is queried every step).
pub const MAX_FIXTURES: usize = 16;

/// What a fixture asks of the tip.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    /// Keep out of the solid.
    #[default]
    Forbidden,
    /// Stay on the surface, within `band`.
    Guide,
}

/// What of the instrument a fixture keeps out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Guards {
    /// The tip estimate, a point.
    #[default]
    Tip,
    /// The shaft below the fulcrum estimate to the tip estimate: a capsule of
    /// `robot.instrument_radius` (forbidden fixtures only).
    Shaft,
}

/// `[fixtures.collider]`: the true instrument — wrist to tip, a capsule of
/// `robot.instrument_radius` — touches the fixture's shape in the physics. A penalty contact on
/// parry's contact between the two (the deepest point, its normal): `(k s + b ṡ)⁺ n` on the
/// instrument's link at the shaft's deepest point, on every physics substep, apart from any force
/// rendered at an estimate. Soft tissue is compliant: the stiffness is the organ's, N/m (rapier's
/// own contacts are rigid constraints with one softness for the whole world).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColliderSection {
    /// N/m (default: 2000).
    #[serde(default = "default_wall_stiffness")]
    pub stiffness: NonNegative,
    /// N·s/m on the penetration rate (default: 0).
    #[serde(default)]
    pub damping: NonNegative,
}

/// The true instrument against one fixture ([`ColliderSection`]), on the last physics substep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstrumentContact {
    /// The shaft's penetration into the shape, m (positive inside).
    pub penetration: f64,
    /// The fixture's force on the instrument, N (zero out of contact).
    pub force_world: Vector3<f64>,
    /// Where it acts: the shaft's point deepest in the shape, m.
    pub point_world: Point3<f64>,
}

/// The contact of a fixture with the true instrument, its state from substep to substep.
#[derive(Debug, Clone)]
struct Touch {
    law: ForceLaw,
    prev_depth: Option<f64>,
    last: Option<InstrumentContact>,
}

/// The frame a fixture's `position` is given in.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Origin {
    /// From the incision at t = 0, along the world's axes (as `[virtual_wall]` is placed).
    #[default]
    Incision,
    /// The world's origin.
    World,
}

/// `[[fixtures]]`: a virtual fixture of any shape, rendered at one of the tip estimates through
/// the lever about a fulcrum estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixtureSection {
    /// Names the fixture's columns, rows and recording (a plain word: letters, digits, `-`, `_`).
    pub name: String,
    /// The shape, in the fixture's frame (`{ kind = "ball", radius = 0.04 }`, …).
    pub shape: FixtureShape,
    /// Position of the fixture's frame, m (from `relative_to`; default: [0, 0, 0]).
    #[serde(default)]
    pub position: [f64; 3],
    /// Orientation of the fixture's frame (roll, pitch, yaw about fixed x, y, z), degrees
    /// (default: [0, 0, 0]).
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// `incision` (at t = 0; default) or `world`.
    #[serde(default)]
    pub relative_to: Origin,
    /// `forbidden` (default) or `guide`.
    #[serde(default)]
    pub role: Role,
    /// What it keeps out: `tip` (default) or `shaft` (a forbidden fixture only).
    #[serde(default)]
    pub guards: Guards,
    /// A guide's free band about its surface, m (guides only; default: 0).
    #[serde(default)]
    pub band: Option<NonNegative>,
    /// N/m (default: 2000).
    #[serde(default = "default_wall_stiffness")]
    pub stiffness: NonNegative,
    /// N·s/m on the estimated penetration rate (default: 0).
    #[serde(default)]
    pub damping: NonNegative,
    /// The tip estimate the fixture is rendered at (default: `ekf+refined`).
    #[serde(default = "default_wall_tip")]
    pub tip: String,
    /// The fulcrum estimate the lever is computed about (default: `ekf+refined`).
    #[serde(default = "default_wall_tip")]
    pub lever_fulcrum: String,
    /// Shortest lever arm (wrist to fulcrum) rendered, m (default: 0.02).
    #[serde(default = "default_min_lever")]
    pub min_lever_arm: Positive,
    /// The true instrument touches the shape too (`{ stiffness = …, damping = … }`; default:
    /// none): see [`ColliderSection`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collider: Option<ColliderSection>,
    /// A mesh shape's solid, read from its file when the scene is loaded
    /// ([`FixtureSection::resolve`]).
    #[serde(skip)]
    pub mesh: Option<std::sync::Arc<MeshSolid>>,
}

impl FixtureSection {
    /// Reads a mesh shape's file (relative to `scene_dir`) and builds its solid once; nothing
    /// for the primitives. The error names the fixture, the file and what is wrong with it.
    pub fn resolve(
        &mut self,
        scene_dir: &Path,
        scene_path: &Path,
        index: usize,
    ) -> Result<(), SceneError> {
        let (file, scale, convex) = match &self.shape {
            FixtureShape::Trimesh { file, scale } => (file, *scale, false),
            FixtureShape::ConvexMesh { file, scale } => (file, *scale, true),
            _ => {
                self.mesh = None;
                return Ok(());
            }
        };
        if !(scale.is_finite() && scale > 0.0) {
            return Err(SceneError::Invalid {
                path: scene_path.to_owned(),
                field: format!("fixtures[{index}].shape.scale"),
                value: number_text(scale),
                requirement: "finite and > 0, m per unit of the file",
            });
        }
        let path = scene_dir.join(file);
        let mesh = MeshSolid::read(&path, scale, convex).map_err(|e| SceneError::Fixture {
            path: scene_path.to_owned(),
            at: format!("fixtures[{index}].shape.file ({})", path.display()),
            message: match e {
                FixtureError::Mesh(m) => m,
                other => other.to_string(),
            },
        })?;
        self.mesh = Some(std::sync::Arc::new(mesh));
        Ok(())
    }

    /// The fixture's pose in the world, its position taken from `incision0_world` or the origin.
    pub fn world_from_fixture(&self, incision0_world: &Point3<f64>) -> Isometry3<f64> {
        let origin = match self.relative_to {
            Origin::Incision => incision0_world.coords,
            Origin::World => Vector3::zeros(),
        };
        let [roll, pitch, yaw] = self.rpy_deg.map(f64::to_radians);
        Isometry3::from_parts(
            Translation3::from(origin + Vector3::from(self.position)),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }

    /// The fixture's solid (an error names `fixtures[index]` and what is wrong).
    pub fn fixture(
        &self,
        incision0_world: &Point3<f64>,
        scene_path: &Path,
        index: usize,
    ) -> Result<Fixture, SceneError> {
        let invalid = |field: String, value: String, requirement| SceneError::Invalid {
            path: scene_path.to_owned(),
            field: format!("fixtures[{index}].shape.{field}"),
            value,
            requirement,
        };
        let pose = self.world_from_fixture(incision0_world);
        let made = match (&self.shape, &self.mesh) {
            (FixtureShape::Trimesh { .. } | FixtureShape::ConvexMesh { .. }, Some(mesh)) => {
                Fixture::from_mesh(mesh, &pose)
            }
            (FixtureShape::Trimesh { file, .. } | FixtureShape::ConvexMesh { file, .. }, None) => {
                return Err(SceneError::Fixture {
                    path: scene_path.to_owned(),
                    at: format!("fixtures[{index}].shape.file ({})", file.display()),
                    message:
                        "not read: a scene made from text reads its files with Scene::resolve_files"
                            .into(),
                });
            }
            _ => Fixture::new(&self.shape, &pose),
        };
        made.map_err(|e| match e {
            FixtureError::Size { field, value } => {
                invalid(field, number_text(value), "finite and > 0, m")
            }
            FixtureError::Normal(n) => invalid(
                "normal".into(),
                format!("{n:?}"),
                "a finite non-zero vector",
            ),
            other => SceneError::Fixture {
                path: scene_path.to_owned(),
                at: format!("fixtures[{index}] ({:?})", self.name),
                message: other.to_string(),
            },
        })
    }

    /// Checks what the fields' types do not: the name, the band and the shape.
    pub fn validate(&self, scene_path: &Path, index: usize) -> Result<(), SceneError> {
        let field = |f: &str| format!("fixtures[{index}].{f}");
        let plain = !self.name.is_empty()
            && self.name.len() <= 64
            && self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !plain {
            return Err(SceneError::Invalid {
                path: scene_path.to_owned(),
                field: field("name"),
                value: format!("{:?}", self.name),
                requirement: "a plain word of at most 64 letters, digits, `-` or `_` (it names CSV columns)",
            });
        }
        if let (Role::Forbidden, Some(band)) = (self.role, self.band) {
            return Err(SceneError::Invalid {
                path: scene_path.to_owned(),
                field: field("band"),
                value: number_text(band.get()),
                requirement: "left out for a forbidden fixture (a band is a guide's)",
            });
        }
        if let (Role::Guide, Guards::Shaft) = (self.role, self.guards) {
            return Err(SceneError::Invalid {
                path: scene_path.to_owned(),
                field: field("guards"),
                value: "\"shaft\"".into(),
                requirement: "\"tip\" for a guide (a band holds a point on a surface; a shaft is kept out by a forbidden fixture)",
            });
        }
        // The shape's own checks (a half-space's normal): the pose at the origin is enough.
        self.fixture(&Point3::origin(), scene_path, index)
            .map(|_| ())
    }

    /// The renderer of this fixture, at the tip and about the fulcrum of `bank` the section
    /// names; a shaft it guards has `instrument_radius` m.
    pub fn build(
        &self,
        incision0_world: &Point3<f64>,
        bank: &EstimatorBank,
        instrument_radius: f64,
        scene_path: &Path,
        index: usize,
    ) -> Result<FixtureRenderer, SceneError> {
        Ok(FixtureRenderer {
            name: self.name.clone(),
            guards: self.guards,
            instrument_radius,
            fixture: self.fixture(incision0_world, scene_path, index)?,
            law: ForceLaw {
                stiffness: self.stiffness.get(),
                damping: self.damping.get(),
                band: match self.role {
                    Role::Forbidden => None,
                    Role::Guide => Some(self.band.map_or(0.0, NonNegative::get)),
                },
            },
            at: RenderAt::resolve(
                &self.tip,
                &self.lever_fulcrum,
                self.min_lever_arm.get(),
                bank,
                scene_path,
                &format!("fixtures[{index}]"),
            )?,
            prev_depth: None,
            last: WallReport {
                true_penetration: f64::NAN,
                estimated_penetration: None,
                tip_force_world: Vector3::zeros(),
                haptic_force_world: Vector3::zeros(),
            },
            last_contact: None,
            touch: self.collider.map(|c| Touch {
                law: ForceLaw {
                    stiffness: c.stiffness.get(),
                    damping: c.damping.get(),
                    band: None,
                },
                prev_depth: None,
                last: None,
            }),
            last_shaft_point: None,
            last_true_surface: None,
        })
    }
}

/// The force of a fixture along its normal, N, for a penetration `s` (m) changing at `rate`
/// (m/s): the law of the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceLaw {
    /// N/m.
    pub stiffness: f64,
    /// N·s/m.
    pub damping: f64,
    /// A guide's band, m (`None`: forbidden).
    pub band: Option<f64>,
}

impl ForceLaw {
    /// The signed force along the outward normal (positive pushes out), N.
    pub fn magnitude(&self, s: f64, rate: f64) -> f64 {
        let (excess, pushes) = match self.band {
            None if s > 0.0 => (s, true),
            Some(band) if s > band => (s - band, true),
            Some(band) if s < -band => (s + band, false),
            _ => return 0.0,
        };
        let f = self.stiffness * excess + self.damping * rate;
        if pushes { f.max(0.0) } else { f.min(0.0) }
    }
}

/// Renders one `[[fixtures]]` table (with the virtual wall, step 3 of
/// [`crate::world::World::step`]): the fixture's force at the selected tip estimate, passed to
/// the wrist through the lever about the selected fulcrum estimate.
#[derive(Debug, Clone)]
pub struct FixtureRenderer {
    name: String,
    guards: Guards,
    instrument_radius: f64,
    fixture: Fixture,
    law: ForceLaw,
    at: RenderAt,
    prev_depth: Option<f64>,
    last: WallReport,
    last_contact: Option<Contact>,
    /// The true instrument's contact, for a fixture with a collider.
    touch: Option<Touch>,
    /// A shaft guard's point of the estimated shaft deepest in the fixture (or nearest it).
    last_shaft_point: Option<Point3<f64>>,
    /// The true tip's nearest surface point on the last step (the next query's hint).
    last_true_surface: Option<Point3<f64>>,
}

impl FixtureRenderer {
    /// The fixture's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its solid.
    pub fn fixture(&self) -> &Fixture {
        &self.fixture
    }

    /// Its force law.
    pub fn law(&self) -> &ForceLaw {
        &self.law
    }

    /// The last step's report: the penetration of the true tip (after the step) and of the
    /// estimate, the force on the estimated tip and at the wrist.
    pub fn report(&self) -> &WallReport {
        &self.last
    }

    /// Where the estimated tip was with respect to the fixture on the last step (`None` before a
    /// tip estimate exists).
    pub fn last_contact(&self) -> Option<&Contact> {
        self.last_contact.as_ref()
    }

    /// The fixture's force at the bank's selected tip (or a guarded shaft's deepest point),
    /// through the lever, for the measured wrist
    /// `wrist_meas_world` of an instrument of `length` m; `dt` (s) for the penetration rate.
    /// Returns the wrist force; the report's true penetration waits for
    /// [`FixtureRenderer::finish`].
    pub fn render(
        &mut self,
        bank: &EstimatorBank,
        wrist_meas_world: &Point3<f64>,
        length: f64,
        dt: f64,
    ) -> Vector3<f64> {
        // Where the force acts: the tip, or the shaft's point deepest in the fixture, `arm` m
        // from the wrist along the lever.
        let (contact, arm) = match self.guards {
            Guards::Tip => {
                let near = self.last_contact.map(|c| c.surface_world);
                let contact = self
                    .at
                    .tip(bank)
                    .and_then(|t| self.fixture.contact_near(&t, near.as_ref()));
                (contact, length)
            }
            Guards::Shaft => {
                let shaft =
                    self.at
                        .fulcrum(bank)
                        .zip(self.at.tip(bank))
                        .and_then(|(fulcrum, tip)| {
                            let c = self.fixture.shaft_contact(
                                &fulcrum,
                                &tip,
                                self.instrument_radius,
                            )?;
                            let lever = Unit::try_new(fulcrum - wrist_meas_world, 1e-12)?;
                            Some((c, (c.shaft_world - wrist_meas_world).dot(&lever)))
                        });
                self.last_shaft_point = shaft.map(|(c, _)| c.shaft_world);
                (
                    shaft.map(|(c, _)| c.contact),
                    shaft.map_or(length, |(_, a)| a),
                )
            }
        };
        let depth = contact.map(|c| c.penetration);
        let rate = match (depth, self.prev_depth) {
            (Some(d), Some(p)) => (d - p) / dt,
            _ => 0.0,
        };
        self.prev_depth = depth;
        let tip_force = contact.map_or_else(Vector3::zeros, |c| {
            c.normal_world.into_inner() * self.law.magnitude(c.penetration, rate)
        });
        let haptic = self.at.wrist_force(bank, &tip_force, wrist_meas_world, arm);
        self.last_contact = contact;
        self.last = WallReport {
            true_penetration: f64::NAN,
            estimated_penetration: depth,
            tip_force_world: tip_force,
            haptic_force_world: haptic,
        };
        haptic
    }

    /// Fills in the true penetration after the step, of the true tip `true_tip_world` or of
    /// the true shaft below the incision, `true_shaft_world` (from the incision to the tip; see
    /// `Truth::shaft_below_incision`); NaN for a pose that is not finite.
    pub fn finish(
        &mut self,
        true_tip_world: &Point3<f64>,
        true_shaft_world: &(Point3<f64>, Point3<f64>),
    ) {
        let contact = match self.guards {
            Guards::Tip => {
                let near = self
                    .last_true_surface
                    .or(self.last_contact.map(|c| c.surface_world));
                let contact = self.fixture.contact_near(true_tip_world, near.as_ref());
                self.last_true_surface = contact.map(|c| c.surface_world);
                contact
            }
            Guards::Shaft => {
                let (top, bottom) = true_shaft_world;
                self.fixture
                    .shaft_contact(top, bottom, self.instrument_radius)
                    .map(|c| c.contact)
            }
        };
        self.last.true_penetration = contact.map_or(f64::NAN, |c| c.penetration);
    }

    /// Where it is rendered.
    pub fn render_at(&self) -> &RenderAt {
        &self.at
    }

    /// Does the true instrument touch this fixture (`[fixtures.collider]`)?
    pub fn has_collider(&self) -> bool {
        self.touch.is_some()
    }

    /// A physics substep of `dt` s: the force of the fixture on the true instrument, wrist
    /// `wrist_world` to tip `tip_world`, and where it acts (`None`: no collider, out of contact,
    /// or a pose that is not finite).
    pub fn touch(
        &mut self,
        wrist_world: &Point3<f64>,
        tip_world: &Point3<f64>,
        dt: f64,
    ) -> Option<(Vector3<f64>, Point3<f64>)> {
        let t = self.touch.as_mut()?;
        let c = self
            .fixture
            .shaft_contact(wrist_world, tip_world, self.instrument_radius);
        let depth = c.map(|c| c.contact.penetration);
        let rate = match (depth, t.prev_depth) {
            (Some(d), Some(p)) => (d - p) / dt,
            _ => 0.0,
        };
        t.prev_depth = depth;
        t.last = c.map(|c| InstrumentContact {
            penetration: c.contact.penetration,
            force_world: c.contact.normal_world.into_inner()
                * t.law.magnitude(c.contact.penetration, rate),
            point_world: c.shaft_world,
        });
        t.last
            .filter(|c| c.force_world != Vector3::zeros())
            .map(|c| (c.force_world, c.point_world))
    }

    /// The true instrument's contact on the last physics substep (`None`: no collider, or no
    /// substep yet).
    pub fn instrument_contact(&self) -> Option<&InstrumentContact> {
        self.touch.as_ref()?.last.as_ref()
    }

    /// Energy stored in the contact with the instrument wrist `wrist_world` to tip `tip_world`,
    /// J (`½ k s²` while in; zero without a collider).
    pub fn contact_energy(&self, wrist_world: &Point3<f64>, tip_world: &Point3<f64>) -> f64 {
        let Some(t) = &self.touch else { return 0.0 };
        self.fixture
            .shaft_contact(wrist_world, tip_world, self.instrument_radius)
            .map_or(0.0, |c| {
                let s = c.contact.penetration.max(0.0);
                0.5 * t.law.stiffness * s * s
            })
    }

    /// What the fixture keeps out.
    pub fn guards(&self) -> Guards {
        self.guards
    }

    /// A shaft guard's point of the estimated shaft deepest in the fixture (outside: nearest
    /// it) on the last step; `None` for a tip guard.
    pub fn last_shaft_point(&self) -> Option<&Point3<f64>> {
        self.last_shaft_point.as_ref()
    }
}

fn check_pose(iso: &Isometry3<f64>) -> Result<(), FixtureError> {
    let finite = iso.translation.vector.iter().all(|v| v.is_finite())
        && iso.rotation.coords.iter().all(|v| v.is_finite());
    if finite {
        Ok(())
    } else {
        Err(FixtureError::Pose)
    }
}

/// A mesh's solid in its own frame, its BVH built once: a closed oriented mesh or a convex hull.
#[derive(Clone)]
pub struct MeshSolid {
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    shape: SharedShape,
}

impl std::fmt::Debug for MeshSolid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshSolid")
            .field("vertices", &self.vertices.len())
            .field("triangles", &self.triangles.len())
            .finish()
    }
}

impl PartialEq for MeshSolid {
    fn eq(&self, other: &Self) -> bool {
        self.vertices == other.vertices && self.triangles == other.triangles
    }
}

impl MeshSolid {
    /// A closed triangle mesh (triangles counter-clockwise seen from outside). Refused: an
    /// empty mesh, more than [`MAX_TRIANGLES`], a vertex that is not finite, an index out of
    /// range, a triangle without area, and an edge not shared by exactly two triangles in
    /// opposite directions (open, non-manifold, or inconsistently oriented: inside and outside
    /// would not be defined); the error names the triangle or the edge.
    pub fn closed(
        vertices: Vec<Point3<f64>>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<Self, FixtureError> {
        check_triangles(&vertices, &triangles)?;
        // Closedness on the mesh with its duplicate positions merged (an STL or OBJ may repeat a
        // position under two indices): parry's merge, then every edge checked.
        let shape = SharedShape::trimesh_with_flags(
            vertices.iter().map(|p| vector(&p.coords)).collect(),
            triangles.clone(),
            TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
        )
        .map_err(|e| FixtureError::Mesh(e.to_string()))?;
        if let Some(merged) = shape.as_trimesh() {
            check_closed(merged.vertices(), merged.indices())?;
            check_volume(
                signed_volume(merged.vertices(), merged.indices()),
                merged.vertices(),
                "the mesh",
            )?;
        }
        Ok(Self {
            vertices,
            triangles,
            shape,
        })
    }

    /// The convex hull of `vertices` (at least four, not all in a plane).
    pub fn convex_hull(vertices: Vec<Point3<f64>>) -> Result<Self, FixtureError> {
        if !vertices
            .iter()
            .all(|p| p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(FixtureError::Mesh("a vertex is not finite".into()));
        }
        let points: Vec<Vector> = vertices.iter().map(|p| vector(&p.coords)).collect();
        let shape = SharedShape::convex_hull(&points).ok_or_else(|| {
            FixtureError::Mesh(format!(
                "the convex hull of its {} vertices has no volume (fewer than four, or all in a plane)",
                vertices.len()
            ))
        })?;
        let (hull_points, triangles) = shape
            .as_convex_polyhedron()
            .map(|c| c.to_trimesh())
            .unwrap_or_default();
        if hull_points.len() > MAX_HULL_VERTICES {
            return Err(FixtureError::Mesh(format!(
                "its convex hull has {} vertices: at most {MAX_HULL_VERTICES} (a hull is queried through its vertices: simplify the mesh)",
                hull_points.len()
            )));
        }
        check_volume(
            signed_volume(&hull_points, &triangles),
            &hull_points,
            "its convex hull",
        )?;
        Ok(Self {
            vertices,
            triangles,
            shape,
        })
    }

    /// Reads `path` (`.stl`, binary or ASCII, or `.obj`, by its extension), its coordinates
    /// times `scale` (m per file unit): a closed mesh, or (`convex`) the hull of its vertices.
    /// The error says what is wrong with the file.
    pub fn read(path: &Path, scale: f64, convex: bool) -> Result<Self, FixtureError> {
        let (vertices, triangles) = read_mesh_file(path, scale).map_err(FixtureError::Mesh)?;
        // Anatomy, an instrument or an operating room: from 0.1 mm to 100 m across.
        let (lo, hi) = bounding_box(&vertices);
        let across = (hi - lo).norm();
        if !vertices.is_empty() && !(MESH_SIZE_M.0..=MESH_SIZE_M.1).contains(&across) {
            return Err(FixtureError::Mesh(format!(
                "is {} m across at scale {}: a mesh must be {} to {} m across (is the scale the file's unit in metres?)",
                number_text(across),
                number_text(scale),
                MESH_SIZE_M.0,
                MESH_SIZE_M.1
            )));
        }
        if convex {
            Self::convex_hull(vertices)
        } else {
            Self::closed(vertices, triangles)
        }
    }

    /// Its triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The corners of its vertices' bounding box, in its own frame, m.
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        bounding_box(&self.vertices)
    }
}

/// The corners of the points' bounding box (the origin twice for none).
fn bounding_box(points: &[Point3<f64>]) -> (Point3<f64>, Point3<f64>) {
    let first = points.first().copied().unwrap_or_else(Point3::origin);
    points
        .iter()
        .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p)))
}

/// The volume a closed mesh encloses, m³: positive for triangles counter-clockwise seen from
/// outside, negative for a mesh inside out (the divergence theorem over its triangles).
fn signed_volume(vertices: &[Vector], triangles: &[[u32; 3]]) -> f64 {
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|k| vertices[k as usize]);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// A solid's volume against its size: refused when it encloses none (a sheet, a flat hull) or
/// is inside out.
fn check_volume(volume: f64, vertices: &[Vector], what: &str) -> Result<(), FixtureError> {
    let points: Vec<Point3<f64>> = vertices.iter().map(|v| point3(*v)).collect();
    let (lo, hi) = bounding_box(&points);
    let across = (hi - lo).norm();
    // A tenth of a micrometre thick over its size, or less: flat.
    if volume.abs() <= 1e-7 * across * across * across {
        return Err(FixtureError::Mesh(format!(
            "{what} encloses no volume ({} m³ for {} m across): it is flat",
            number_text(volume),
            number_text(across)
        )));
    }
    if volume < 0.0 {
        return Err(FixtureError::Mesh(format!(
            "{what} is inside out (signed volume {} m³): its triangles must be counter-clockwise seen from outside (reverse their order)",
            number_text(volume)
        )));
    }
    Ok(())
}

/// Vertices and triangles of a mesh file, in metres (file units times `scale`).
fn read_mesh_file(path: &Path, scale: f64) -> Result<TriangleMesh, String> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot be read: {e}"))?;
    if meta.is_dir() {
        return Err("is a folder, not a mesh file".into());
    }
    // A FIFO, a socket or a device has no size to check and may never end: refused.
    if !meta.is_file() {
        return Err(
            "is not a regular file (a pipe, socket or device): a mesh is read from a file".into(),
        );
    }
    let size = meta.len();
    if size > MAX_MESH_BYTES {
        return Err(format!(
            "is {size} bytes: at most {MAX_MESH_BYTES} are read (about {MAX_TRIANGLES} triangles)"
        ));
    }
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if !matches!(extension.as_deref(), Some("stl" | "obj")) {
        return Err("is not a mesh file this reads: its name must end in .stl or .obj".to_string());
    }
    // Read whole, at most the cap (a file growing while it is read stops there).
    let mut bytes = Vec::with_capacity(size as usize);
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_MESH_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| format!("cannot be read: {e}"))?;
    if bytes.len() as u64 > MAX_MESH_BYTES {
        return Err(format!(
            "is over {MAX_MESH_BYTES} bytes: at most that many are read"
        ));
    }
    let size = bytes.len() as u64;
    let mut reader = std::io::Cursor::new(&bytes[..]);
    let (vertices, triangles): (Vec<[f64; 3]>, Vec<[u32; 3]>) = match extension.as_deref() {
        Some("stl") => {
            check_binary_stl_count(&bytes, size)?;
            let mesh = stl_io::read_stl(&mut reader)
                .map_err(|e| format!("is not a readable STL file: {e}"))?;
            let triangles = mesh
                .faces
                .iter()
                .map(|f| f.vertices.map(|k| k as u32))
                .collect();
            let vertices = mesh
                .vertices
                .iter()
                .map(|v| [v[0], v[1], v[2]].map(f64::from))
                .collect();
            (vertices, triangles)
        }
        Some("obj") => {
            let options = tobj::LoadOptions {
                triangulate: true,
                ignore_points: true,
                ignore_lines: true,
                ..Default::default()
            };
            // Materials are not read: a mesh file names only itself.
            let (models, _) = tobj::load_obj_buf(&mut reader, &options, |_| {
                Err(tobj::LoadError::MaterialParseError)
            })
            .map_err(|e| format!("is not a readable OBJ file: {e}"))?;
            let mut vertices = Vec::new();
            let mut triangles = Vec::new();
            for m in &models {
                let offset = vertices.len() as u32;
                vertices.extend(
                    m.mesh
                        .positions
                        .chunks_exact(3)
                        .map(|p| [p[0], p[1], p[2]].map(f64::from)),
                );
                triangles.extend(
                    m.mesh
                        .indices
                        .chunks_exact(3)
                        .map(|t| [t[0] + offset, t[1] + offset, t[2] + offset]),
                );
            }
            (vertices, triangles)
        }
        _ => {
            return Err(
                "is not a mesh file this reads: its name must end in .stl or .obj".to_string(),
            );
        }
    };
    if triangles.len() > MAX_TRIANGLES {
        return Err(format!(
            "has {} triangles: at most {MAX_TRIANGLES}",
            triangles.len()
        ));
    }
    Ok((
        vertices
            .into_iter()
            .map(|v| Point3::from(Vector3::from(v) * scale))
            .collect(),
        triangles,
    ))
}

/// A binary STL's triangle count (its header) against the file's size and the cap, before any
/// triangle is read. ASCII files (starting `solid` and not of a binary's exact size) pass.
fn check_binary_stl_count(bytes: &[u8], size: u64) -> Result<(), String> {
    let Some(head) = bytes.get(..84) else {
        return Err(format!("is {size} bytes: too short for an STL file"));
    };
    let count = u64::from(u32::from_le_bytes([head[80], head[81], head[82], head[83]]));
    let binary_size = 84 + 50 * count;
    if head.starts_with(b"solid") && size != binary_size {
        return Ok(());
    }
    if count > MAX_TRIANGLES as u64 {
        return Err(format!(
            "says it has {count} triangles: at most {MAX_TRIANGLES}"
        ));
    }
    if size != binary_size {
        return Err(format!(
            "says it has {count} triangles ({binary_size} bytes) but is {size} bytes: truncated or not a binary STL"
        ));
    }
    Ok(())
}

/// Triangles that index existing vertices and have an area; vertices finite.
fn check_triangles(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> Result<(), FixtureError> {
    if triangles.is_empty() {
        return Err(FixtureError::Mesh("has no triangle".into()));
    }
    if triangles.len() > MAX_TRIANGLES {
        return Err(FixtureError::Mesh(format!(
            "has {} triangles: at most {MAX_TRIANGLES}",
            triangles.len()
        )));
    }
    if let Some(k) = vertices
        .iter()
        .position(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        return Err(FixtureError::Mesh(format!("vertex {k} is not finite")));
    }
    for (k, t) in triangles.iter().enumerate() {
        let Some([a, b, c]) = t
            .iter()
            .map(|&i| vertices.get(i as usize))
            .collect::<Option<Vec<_>>>()
            .and_then(|v| <[&Point3<f64>; 3]>::try_from(v).ok())
        else {
            return Err(FixtureError::Mesh(format!(
                "triangle {k} {t:?} names a vertex beyond the {} there are",
                vertices.len()
            )));
        };
        let longest = [(b - a).norm(), (c - b).norm(), (a - c).norm()]
            .into_iter()
            .fold(0.0, f64::max);
        if t[0] == t[1] || t[1] == t[2] || t[2] == t[0] {
            continue; // check_closed names a repeated vertex.
        }
        if !((b - a).cross(&(c - a)).norm() > 1e-12 * longest * longest) {
            return Err(FixtureError::Mesh(format!(
                "triangle {k} {t:?} has no area (degenerate)"
            )));
        }
    }
    Ok(())
}

/// Every edge of a closed, consistently oriented mesh is used by two triangles, once in each
/// direction.
fn check_closed(vertices: &[Vector], triangles: &[[u32; 3]]) -> Result<(), FixtureError> {
    use std::collections::BTreeMap;
    // Per undirected edge: how many triangles go a → b and b → a (a < b).
    let mut edges = BTreeMap::<(u32, u32), [u32; 2]>::new();
    for t in triangles {
        if t[0] == t[1] || t[1] == t[2] || t[2] == t[0] {
            return Err(FixtureError::Mesh(format!(
                "triangle {t:?} repeats a vertex (degenerate)"
            )));
        }
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default()[usize::from(a > b)] += 1;
        }
    }
    for (&(a, b), &[forward, backward]) in &edges {
        let what = match (forward, backward) {
            (1, 1) => continue,
            (f, b) if f + b == 1 => "used by one triangle only: the mesh is open",
            (f, b) if f + b > 2 => "used by more than two triangles: the mesh is not manifold",
            _ => "used twice in the same direction: the triangles are not consistently oriented",
        };
        let at = |k: u32| {
            vertices
                .get(k as usize)
                .map_or_else(String::new, |v| format!("({}, {}, {})", v.x, v.y, v.z))
        };
        return Err(FixtureError::Mesh(format!(
            "edge {a}–{b}, from {} to {}, is {what}",
            at(a),
            at(b)
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::haptics::VirtualWall;
    use nalgebra::Translation3;
    use proptest::prelude::*;

    fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::translation(x, y, z)
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    fn along(c: &Contact, v: [f64; 3]) -> bool {
        (c.normal_world.into_inner() - Vector3::from(v)).norm() < 1e-12
    }

    #[test]
    fn a_ball_is_the_distance_to_its_centre_against_its_radius() {
        let f = Fixture::new(&FixtureShape::Ball { radius: 0.05 }, &at(0.1, 0.0, -0.1))
            .expect("a ball");
        let inside = f.contact(&Point3::new(0.13, 0.0, -0.1)).expect("finite");
        assert!(
            close(inside.penetration, 0.02) && along(&inside, [1.0, 0.0, 0.0]),
            "{inside:?}"
        );
        assert!((inside.surface_world - Point3::new(0.15, 0.0, -0.1)).norm() < 1e-12);
        let outside = f.contact(&Point3::new(0.1, 0.0, -0.02)).expect("finite");
        assert!(close(outside.penetration, -0.03) && along(&outside, [0.0, 0.0, 1.0]));
        assert!(f.contact(&Point3::new(f64::NAN, 0.0, 0.0)).is_none());
    }

    fn near(a: &Point3<f64>, b: [f64; 3]) -> bool {
        (a - Point3::from(b)).norm() < 1e-9
    }

    #[test]
    fn a_shaft_beside_a_ball_is_its_axis_distance_against_both_radii() {
        // Ball of R = 5 cm at the origin; a vertical shaft of r = 2.5 mm at x: clear of the
        // ball by x − R − r (the nearest point at the ball's equator), into it by the opposite.
        let (big_r, r) = (0.05, 0.0025);
        let f = Fixture::new(&FixtureShape::Ball { radius: big_r }, &at(0.0, 0.0, 0.0))
            .expect("a ball");
        for (x, gap) in [(0.06, 0.0075), (0.052, -0.0005), (0.0515, -0.0010)] {
            let c = f
                .shaft_contact(&Point3::new(x, 0.0, 0.1), &Point3::new(x, 0.0, -0.1), r)
                .expect("finite");
            assert!(
                (c.contact.penetration + gap).abs() < 1e-9,
                "x = {x}: {c:?} (expected penetration {})",
                -gap
            );
            assert!(along(&c.contact, [1.0, 0.0, 0.0]), "x = {x}: {c:?}");
            assert!(near(&c.contact.surface_world, [big_r, 0.0, 0.0]), "{c:?}");
            assert!(near(&c.shaft_world, [x - r, 0.0, 0.0]), "{c:?}");
        }
        // A shaft ending above the ball: its end ball is nearest, straight above.
        let c = f
            .shaft_contact(&Point3::new(0.0, 0.0, 0.2), &Point3::new(0.0, 0.0, 0.07), r)
            .expect("finite");
        assert!(
            (c.contact.penetration + (0.07 - big_r - r)).abs() < 1e-9,
            "{c:?}"
        );
        assert!(along(&c.contact, [0.0, 0.0, 1.0]), "{c:?}");
        assert!(
            f.shaft_contact(&Point3::new(f64::NAN, 0.0, 0.0), &Point3::origin(), r)
                .is_none()
        );
        assert!(
            f.shaft_contact(&Point3::origin(), &Point3::origin(), f64::INFINITY)
                .is_none()
        );
    }

    #[test]
    fn a_slanted_shaft_into_a_half_space_is_deepest_at_its_end() {
        // z < 0 forbidden: the shaft from (0, 0, 0.1) to (0.05, 0, −0.02) is 2 cm + r deep at its
        // end, pushed up.
        let r = 0.002;
        let f = Fixture::new(
            &FixtureShape::HalfSpace {
                normal: [0.0, 0.0, 1.0],
            },
            &at(0.0, 0.0, 0.0),
        )
        .expect("a half-space");
        let c = f
            .shaft_contact(
                &Point3::new(0.0, 0.0, 0.1),
                &Point3::new(0.05, 0.0, -0.02),
                r,
            )
            .expect("finite");
        assert!((c.contact.penetration - (0.02 + r)).abs() < 1e-9, "{c:?}");
        assert!(along(&c.contact, [0.0, 0.0, 1.0]), "{c:?}");
        assert!(near(&c.shaft_world, [0.05, 0.0, -0.02 - r]), "{c:?}");
        // The same, the plane 7.5 cm down and the shaft with it (parry's contact in the other
        // order met it 7.5 cm up).
        let low = Fixture::new(
            &FixtureShape::HalfSpace {
                normal: [0.0, 0.0, 1.0],
            },
            &at(0.0, 0.0, -0.075),
        )
        .expect("a half-space");
        let c = low
            .shaft_contact(
                &Point3::new(0.0, 0.0, 0.1 - 0.075),
                &Point3::new(0.05, 0.0, -0.02 - 0.075),
                r,
            )
            .expect("finite");
        assert!((c.contact.penetration - (0.02 + r)).abs() < 1e-9, "{c:?}");
        assert!(near(&c.shaft_world, [0.05, 0.0, -0.095 - r]), "{c:?}");
        // Apart: 3 cm above it, clear by 3 cm − r, the nearest point straight above.
        let c = low
            .shaft_contact(
                &Point3::new(0.0, 0.0, 0.1 - 0.075),
                &Point3::new(0.0, 0.0, 0.03 - 0.075),
                r,
            )
            .expect("finite");
        assert!((c.contact.penetration + (0.03 - r)).abs() < 1e-9, "{c:?}");
        assert!(along(&c.contact, [0.0, 0.0, 1.0]), "{c:?}");
        assert!(near(&c.shaft_world, [0.0, 0.0, -0.045 - r]), "{c:?}");
    }

    #[test]
    fn a_shaft_crossing_a_vessel_is_the_distance_of_the_two_axes() {
        // A vessel as a capsule along y (r_v = 4 mm) 3 cm below the origin; a shaft along z
        // (r = 2.5 mm) at x passes it at |x| between the axes.
        let (rv, r) = (0.004, 0.0025);
        let vessel = Fixture::new(
            &FixtureShape::Capsule {
                half_height: 0.05,
                radius: rv,
            },
            &Isometry3::from_parts(
                Translation3::new(0.0, 0.0, -0.03),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            ),
        )
        .expect("a capsule");
        for x in [0.02, 0.008, 0.006, -0.005] {
            let c = vessel
                .shaft_contact(&Point3::new(x, 0.0, 0.1), &Point3::new(x, 0.0, -0.1), r)
                .expect("finite");
            let expected = rv + r - f64::abs(x);
            assert!(
                (c.contact.penetration - expected).abs() < 1e-9,
                "x = {x}: {c:?}, expected {expected}"
            );
            // GJK between the two round shapes converges to about 1e-7 m.
            let normal = c.contact.normal_world.into_inner();
            assert!(
                (normal - Vector3::new(x.signum(), 0.0, 0.0)).norm() < 1e-6,
                "{c:?}"
            );
            let on_shaft = Point3::new(x - x.signum() * r, 0.0, -0.03);
            assert!((c.shaft_world - on_shaft).norm() < 1e-6, "x = {x}: {c:?}");
        }
    }

    #[test]
    fn a_shaft_inside_a_closed_mesh_is_known_from_its_tip() {
        // An icosphere (R = 5 cm): a short shaft deep inside touches no triangle, and is as deep
        // as its end ball at the centre, R + r (within the tessellation's sagitta, < 0.5 mm at 3
        // levels).
        let (v, t) = icosphere(0.05, 3);
        let f = Fixture::closed_mesh(&v, &t, &at(0.0, 0.0, 0.0)).expect("closed");
        let r = 0.0025;
        let c = f
            .shaft_contact(&Point3::new(0.0, 0.0, 0.01), &Point3::new(0.0, 0.0, 0.0), r)
            .expect("finite");
        assert!((c.contact.penetration - (0.05 + r)).abs() < 5e-4, "{c:?}");
        // Crossing the surface: as deep as against the ball itself, within the sagitta.
        let ball =
            Fixture::new(&FixtureShape::Ball { radius: 0.05 }, &at(0.0, 0.0, 0.0)).expect("a ball");
        for x in [0.06, 0.051, 0.049] {
            let (top, bottom) = (Point3::new(x, 0.01, 0.1), Point3::new(x, 0.01, -0.1));
            let mesh = f.shaft_contact(&top, &bottom, r).expect("finite");
            let exact = ball.shaft_contact(&top, &bottom, r).expect("finite");
            assert!(
                (mesh.contact.penetration - exact.contact.penetration).abs() < 5e-4,
                "x = {x}: mesh {mesh:?}, ball {exact:?}"
            );
        }
        // Shafts of every direction passing within 1 cm of the surface (a fixed pseudo-random
        // set): the march along the axis finds the ball's exact depth within the sagitta.
        let mut seed = 12345u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..60 {
            let d = Vector3::new(uniform(), uniform(), uniform()).normalize();
            let off = Vector3::new(uniform(), uniform(), uniform());
            let side = (off - d * off.dot(&d)).normalize();
            let centre = Point3::from(side * (0.05 + 0.01 * uniform()));
            let (top, bottom) = (
                centre - d * 0.08,
                centre + d * (0.02 + 0.04 * uniform().abs()),
            );
            let mesh = f.shaft_contact(&top, &bottom, r).expect("finite");
            let exact = ball.shaft_contact(&top, &bottom, r).expect("finite");
            assert!(
                (mesh.contact.penetration - exact.contact.penetration).abs() < 5e-4,
                "{top} to {bottom}: mesh {mesh:?}, ball {exact:?}"
            );
        }
    }

    #[test]
    fn a_turned_cuboid_answers_in_the_world_frame() {
        // 20 × 10 × 4 cm, turned a quarter about z: its long side along the world's y.
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, -0.1),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let shape = FixtureShape::Cuboid {
            half_extents: [0.1, 0.05, 0.02],
        };
        let f = Fixture::new(&shape, &pose).expect("a box");
        // 1 cm inside its top face: 1 cm deep, pushed up.
        let top = f.contact(&Point3::new(0.0, 0.08, -0.09)).expect("finite");
        assert!(
            close(top.penetration, 0.01) && along(&top, [0.0, 0.0, 1.0]),
            "{top:?}"
        );
        // Beyond its end along the world's y: 2 cm out.
        let end = f.contact(&Point3::new(0.0, 0.12, -0.1)).expect("finite");
        assert!(
            close(end.penetration, -0.02) && along(&end, [0.0, 1.0, 0.0]),
            "{end:?}"
        );
        // Its half width along the world's x is 5 cm: a point at x = 9 cm is 4 cm out.
        let side = f.contact(&Point3::new(0.09, 0.0, -0.1)).expect("finite");
        assert!(
            close(side.penetration, -0.04) && along(&side, [1.0, 0.0, 0.0]),
            "{side:?}"
        );
    }

    #[test]
    fn a_capsule_is_a_swept_ball_along_its_z() {
        let shape = FixtureShape::Capsule {
            half_height: 0.05,
            radius: 0.01,
        };
        let f = Fixture::new(&shape, &at(0.0, 0.0, 0.0)).expect("a capsule");
        // Beside the segment: 5 mm inside its side.
        let side = f.contact(&Point3::new(0.005, 0.0, 0.02)).expect("finite");
        assert!(
            close(side.penetration, 0.005) && along(&side, [1.0, 0.0, 0.0]),
            "{side:?}"
        );
        // Beyond the end cap, off the axis: distance to the end point minus the radius.
        let p = Point3::new(0.03, 0.0, 0.09);
        let cap = f.contact(&p).expect("finite");
        let expect = (p - Point3::new(0.0, 0.0, 0.05)).norm() - 0.01;
        assert!(close(cap.penetration, -expect), "{cap:?} vs {expect}");
        let n = (p - Point3::new(0.0, 0.0, 0.05)).normalize();
        assert!((cap.normal_world.into_inner() - n).norm() < 1e-12);
    }

    #[test]
    fn a_cylinder_is_along_its_z_with_flat_caps() {
        let shape = FixtureShape::Cylinder {
            half_height: 0.05,
            radius: 0.02,
        };
        let f = Fixture::new(&shape, &at(0.0, 0.0, -0.1)).expect("a cylinder");
        // Half the radius off the axis at mid height: the side is nearer (1 cm) than a cap (5 cm).
        let mid = f.contact(&Point3::new(0.01, 0.0, -0.1)).expect("finite");
        assert!(
            close(mid.penetration, 0.01) && along(&mid, [1.0, 0.0, 0.0]),
            "{mid:?}"
        );
        // 1 mm below the top cap, on the axis.
        let top = f.contact(&Point3::new(0.0, 0.0, -0.051)).expect("finite");
        assert!(
            close(top.penetration, 0.001) && along(&top, [0.0, 0.0, 1.0]),
            "{top:?}"
        );
        // Beside it, 3 cm from the axis: 1 cm out, whatever the height within the caps.
        let beside = f.contact(&Point3::new(0.0, 0.03, -0.13)).expect("finite");
        assert!(close(beside.penetration, -0.01) && along(&beside, [0.0, 1.0, 0.0]));
    }

    #[test]
    fn a_zero_or_nan_normal_and_a_nan_pose_are_refused() {
        for normal in [[0.0; 3], [f64::NAN, 0.0, 1.0]] {
            let e = Fixture::new(&FixtureShape::HalfSpace { normal }, &at(0.0, 0.0, 0.0));
            assert!(matches!(e, Err(FixtureError::Normal(_))), "{e:?}");
        }
        let e = Fixture::new(
            &FixtureShape::Ball { radius: 0.01 },
            &at(f64::NAN, 0.0, 0.0),
        );
        assert!(matches!(e, Err(FixtureError::Pose)));
    }

    /// A unit icosahedron's vertices and counter-clockwise faces, subdivided `levels` times and
    /// pushed out onto the sphere of `radius`.
    fn icosphere(radius: f64, levels: usize) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        let t = (1.0 + 5f64.sqrt()) / 2.0;
        let mut v: Vec<Vector3<f64>> = [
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
        .map(|p| Vector3::from(*p).normalize())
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
        for _ in 0..levels {
            let mut mid = std::collections::HashMap::new();
            let mut split = |a: u32, b: u32, v: &mut Vec<Vector3<f64>>| -> u32 {
                *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    v.push(((v[a as usize] + v[b as usize]) / 2.0).normalize());
                    (v.len() - 1) as u32
                })
            };
            let mut next = Vec::new();
            for [a, b, c] in f {
                let (ab, bc, ca) = (
                    split(a, b, &mut v),
                    split(b, c, &mut v),
                    split(c, a, &mut v),
                );
                next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
            }
            f = next;
        }
        (v.iter().map(|p| Point3::from(p * radius)).collect(), f)
    }

    #[test]
    fn a_tessellated_ball_agrees_with_the_ball_within_the_tessellation_error() {
        let r = 0.05;
        let (v, f) = icosphere(r, 3);
        let centre = at(0.0, 0.1, -0.1);
        let mesh = Fixture::closed_mesh(&v, &f, &centre).expect("a closed mesh");
        let ball = Fixture::new(&FixtureShape::Ball { radius: r }, &centre).expect("ball");
        // Level 3 (1280 faces): a flat face is inside the sphere by at most r − √(r² − ρ²) at
        // its centre, ρ its circumradius; ρ ≤ e/√3 for a near-equilateral face of longest edge e
        // (about 0.2 mm here).
        let longest = f
            .iter()
            .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
            .map(|(a, b)| (v[a as usize] - v[b as usize]).norm())
            .fold(0.0, f64::max);
        let sagitta = r - (r * r - longest * longest / 3.0).sqrt();
        let mut rng = 0x2545F4914F6CDD1Du64;
        let mut uniform = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let p = Point3::new(
                0.08 * uniform(),
                0.1 + 0.08 * uniform(),
                -0.1 + 0.08 * uniform(),
            );
            let (m, b) = (
                mesh.contact(&p).expect("finite"),
                ball.contact(&p).expect("finite"),
            );
            assert!(
                (m.penetration - b.penetration).abs() <= sagitta * 1.0001,
                "{p:?}: mesh {} ball {} (sagitta {sagitta})",
                m.penetration,
                b.penetration
            );
            // Inside is inside (away from the surface by more than the tessellation).
            if b.penetration.abs() > sagitta {
                assert_eq!(m.penetration > 0.0, b.penetration > 0.0, "{p:?}");
            }
        }
    }

    #[test]
    fn an_open_or_badly_oriented_or_degenerate_mesh_is_refused_naming_the_edge() {
        let (v, mut f) = icosphere(0.05, 0);
        let pose = at(0.0, 0.0, 0.0);
        let open = Fixture::closed_mesh(&v, &f[1..], &pose).expect_err("open");
        assert!(open.to_string().contains("open"), "{open}");
        f[0].swap(1, 2);
        let flipped = Fixture::closed_mesh(&v, &f, &pose).expect_err("flipped");
        assert!(flipped.to_string().contains("oriented"), "{flipped}");
        f[0].swap(1, 2);
        f.push(f[0]);
        let repeated = Fixture::closed_mesh(&v, &f, &pose).expect_err("three triangles on an edge");
        assert!(repeated.to_string().contains("manifold"), "{repeated}");
        let degenerate = Fixture::closed_mesh(&v, &[[0, 0, 1]], &pose).expect_err("degenerate");
        assert!(
            degenerate.to_string().contains("degenerate"),
            "{degenerate}"
        );
    }

    proptest! {
        /// A half-space fixture is the haptic wall's plane: the same penetration and normal.
        #[test]
        fn a_half_space_is_the_virtual_walls_plane(
            nx in -1.0..1.0f64, ny in -1.0..1.0f64, nz in 0.1..1.0f64,
            ox in -0.2..0.2f64, oy in -0.2..0.2f64, oz in -0.2..0.2f64,
            px in -0.3..0.3f64, py in -0.3..0.3f64, pz in -0.3..0.3f64,
        ) {
            let normal = Unit::new_normalize(Vector3::new(nx, ny, nz));
            let wall = VirtualWall {
                point_world: Point3::new(ox, oy, oz),
                normal_world: normal,
                stiffness: 2000.0,
                damping: 0.0,
            };
            let f = Fixture::new(&FixtureShape::HalfSpace { normal: [nx, ny, nz] }, &at(ox, oy, oz))
                .expect("a half-space");
            let p = Point3::new(px, py, pz);
            let c = f.contact(&p).expect("finite");
            prop_assert!((c.penetration - wall.penetration(&p)).abs() < 1e-12);
            if c.penetration.abs() > 1e-9 {
                prop_assert!((c.normal_world.into_inner() - normal.into_inner()).norm() < 1e-9);
            }
        }

        /// The surface point is on the surface, the normal is a unit vector, and the point is the
        /// surface point plus the penetration against the normal, for every primitive.
        #[test]
        fn the_point_is_its_surface_point_moved_along_the_normal(
            kind in 0usize..4,
            px in -0.1..0.1f64, py in -0.1..0.1f64, pz in -0.1..0.1f64,
        ) {
            let shape = match kind {
                0 => FixtureShape::Ball { radius: 0.04 },
                1 => FixtureShape::Cuboid { half_extents: [0.05, 0.03, 0.02] },
                2 => FixtureShape::Capsule { half_height: 0.03, radius: 0.02 },
                _ => FixtureShape::Cylinder { half_height: 0.03, radius: 0.02 },
            };
            let f = Fixture::new(&shape, &at(0.01, -0.02, 0.03)).expect("a shape");
            let p = Point3::new(px, py, pz);
            let c = f.contact(&p).expect("finite");
            let back = c.surface_world - c.normal_world.into_inner() * c.penetration;
            prop_assert!((back - p).norm() < 1e-9, "{:?} {:?}", p, c);
            let again = f.contact(&c.surface_world).expect("finite");
            prop_assert!(again.penetration.abs() < 1e-9);
        }
    }

    fn forbidden(k: f64, b: f64) -> ForceLaw {
        ForceLaw {
            stiffness: k,
            damping: b,
            band: None,
        }
    }

    #[test]
    fn a_forbidden_fixture_pushes_out_inside_only_and_its_damper_never_pulls() {
        let law = forbidden(2000.0, 50.0);
        // 2000·0.002 + 50·0.01 = 4.5 N out; nothing outside or on the surface.
        assert!(close(law.magnitude(0.002, 0.01), 4.5));
        assert_eq!(law.magnitude(-0.001, 1.0), 0.0);
        assert_eq!(law.magnitude(0.0, 1.0), 0.0);
        assert_eq!(law.magnitude(f64::NAN, 0.0), 0.0);
        // Leaving fast: the damper cannot turn the push into a pull.
        assert_eq!(law.magnitude(0.001, -1.0), 0.0);
    }

    #[test]
    fn a_guide_holds_the_tip_within_its_band_from_both_sides() {
        let law = ForceLaw {
            stiffness: 1000.0,
            damping: 10.0,
            band: Some(0.001),
        };
        // In the band: free, whatever the rate.
        for s in [-0.001, -0.0005, 0.0, 0.0007, 0.001] {
            assert_eq!(law.magnitude(s, 0.3), 0.0, "s = {s}");
        }
        // 2 mm inside: pushed out by 1000·(0.002 − 0.001) = 1 N; 3 mm outside: pulled in by
        // 1000·(−0.003 + 0.001) = −2 N; the damper adds, and never reverses either.
        assert!(close(law.magnitude(0.002, 0.0), 1.0));
        assert!(close(law.magnitude(-0.003, 0.0), -2.0));
        assert!(close(law.magnitude(0.002, 0.05), 1.5));
        assert_eq!(law.magnitude(0.002, -1.0), 0.0);
        assert_eq!(law.magnitude(-0.003, 1.0), 0.0);
    }

    /// The stored energy of a fixture's spring at `p`: ½ k excess², the potential its force is
    /// minus the gradient of.
    fn energy(f: &Fixture, law: &ForceLaw, p: &Point3<f64>) -> f64 {
        let s = f.contact(p).expect("finite").penetration;
        let excess = match law.band {
            None => s.max(0.0),
            Some(b) if s > b => s - b,
            Some(b) if s < -b => s + b,
            Some(_) => 0.0,
        };
        0.5 * law.stiffness * excess * excess
    }

    fn force(f: &Fixture, law: &ForceLaw, p: &Point3<f64>) -> Vector3<f64> {
        let c = f.contact(p).expect("finite");
        c.normal_world.into_inner() * law.magnitude(c.penetration, 0.0)
    }

    proptest! {
        /// Every fixture's spring is conservative: the work its force does along a path is the
        /// drop of its stored energy (so over a slide that ends where it began, no energy is
        /// made). A straight path through each primitive, integrated with 4000 midpoint steps of
        /// length h: exact to O(h²) where the field is smooth; where the nearest face changes
        /// (a cuboid's or cylinder's medial surface, a guide's band edge) the force jumps by
        /// less than 2·F_max and the step there errs by at most h·2·F_max — a wrong normal or
        /// sign errs by the whole energy instead.
        #[test]
        fn a_fixture_force_is_minus_the_gradient_of_its_energy(
            ax in -0.08..0.08f64, ay in -0.08..0.08f64, az in -0.08..0.08f64,
            bx in -0.08..0.08f64, by in -0.08..0.08f64, bz in -0.08..0.08f64,
            which in 0usize..4, guide in proptest::bool::ANY,
        ) {
            let shapes = [
                FixtureShape::Ball { radius: 0.04 },
                FixtureShape::Cuboid { half_extents: [0.03, 0.05, 0.02] },
                FixtureShape::Capsule { half_height: 0.03, radius: 0.02 },
                FixtureShape::Cylinder { half_height: 0.04, radius: 0.03 },
            ];
            let pose = Isometry3::from_parts(
                Translation3::new(0.01, -0.005, 0.002),
                UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7),
            );
            let f = Fixture::new(&shapes[which], &pose).expect("a fixture");
            let law = ForceLaw {
                stiffness: 2000.0,
                damping: 0.0,
                band: guide.then_some(0.005),
            };
            let (a, b) = (Point3::new(ax, ay, az), Point3::new(bx, by, bz));
            let n = 4000;
            let step = (b - a) / n as f64;
            let forces: Vec<Vector3<f64>> = (0..n)
                .map(|k| force(&f, &law, &(a + step * (k as f64 + 0.5))))
                .collect();
            let work: f64 = forces.iter().map(|v| v.dot(&step)).sum();
            let f_max = forces.iter().map(|v| v.norm()).fold(0.0, f64::max);
            let kinks = 3.0 * step.norm() * 2.0 * f_max;
            let drop = energy(&f, &law, &a) - energy(&f, &law, &b);
            prop_assert!(
                (work - drop).abs() < 1e-9 + kinks,
                "work {work} J, energy drop {drop} J (allowed {kinks} J)"
            );
        }
    }
}
