//! The collision model and its distances at the command: GJK, EPA and the floor's support
//! point over the pairs that may be near.

use nalgebra::{IsometryMatrix3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, SupportMap};
use selfmotion_kinematics::{Chain, CollisionGeometry, JointVector, LinkFrames};

use super::{Body, ClearanceError, ClearanceReport, MAX_OBSTACLES, Proximity};
use crate::core::config::{ClearanceConfig, ObstacleConfig, ObstacleShape};

/// A convex primitive parry can take a support point of.
#[derive(Debug, Clone, Copy)]
enum Primitive {
    Cuboid(Cuboid),
    Ball(Ball),
    Cylinder(Cylinder),
    Capsule(Capsule),
}

impl Primitive {
    /// The parry shape, and the rotation from its frame to a URDF-style frame (parry's
    /// cylinders run along y, URDF's along z).
    fn of(geometry: &CollisionGeometry) -> Option<(Primitive, bool)> {
        Some(match *geometry {
            CollisionGeometry::Box { half_extents: h } => (
                Primitive::Cuboid(Cuboid::new(Vector::new(h[0], h[1], h[2]))),
                false,
            ),
            CollisionGeometry::Sphere { radius } => (Primitive::Ball(Ball::new(radius)), false),
            CollisionGeometry::Cylinder { radius, length } => (
                Primitive::Cylinder(Cylinder::new(length / 2.0, radius)),
                true,
            ),
            CollisionGeometry::Capsule { radius, length } => (
                Primitive::Capsule(Capsule::new_z(length / 2.0, radius)),
                false,
            ),
            _ => return None,
        })
    }

    fn support(&self) -> &dyn SupportMap {
        match self {
            Primitive::Cuboid(s) => s,
            Primitive::Ball(s) => s,
            Primitive::Cylinder(s) => s,
            Primitive::Capsule(s) => s,
        }
    }
}

/// The geometry of an obstacle as a kinematics collision geometry.
pub fn obstacle_geometry(o: &ObstacleConfig) -> CollisionGeometry {
    match o.shape {
        ObstacleShape::Box => CollisionGeometry::Box {
            half_extents: o.size.map(|s| s / 2.0),
        },
        ObstacleShape::Sphere => CollisionGeometry::Sphere { radius: o.radius },
        ObstacleShape::Cylinder => CollisionGeometry::Cylinder {
            radius: o.radius,
            length: o.length,
        },
        ObstacleShape::Capsule => CollisionGeometry::Capsule {
            radius: o.radius,
            length: o.length,
        },
    }
}

/// One collision shape of the arm.
#[derive(Debug, Clone, Copy)]
struct LinkShape {
    /// 0 = base, k + 1 = frame k.
    link: usize,
    /// Shape frame in the link frame (parry's axis convention).
    origin: IsometryMatrix3<f64>,
    shape: Primitive,
    radius: f64,
    /// A capsule holding the shape, for the lower bounds: its core segment in the shape frame.
    core: Core,
    /// Pose at the last update.
    pose: Pose,
    center: Vector3<f64>,
    /// The core segment's ends at the last update.
    ends: (Vector3<f64>, Vector3<f64>),
}

/// A capsule (a segment swept by a ball) that holds a primitive: half-length along an axis of the
/// shape frame, and radius.
#[derive(Debug, Clone, Copy)]
struct Core {
    axis: Vector3<f64>,
    half: f64,
    radius: f64,
}

impl Core {
    fn of(shape: &Primitive, bounding: f64) -> Core {
        match shape {
            // parry's cylinders run along y.
            Primitive::Cylinder(c) => Core {
                axis: Vector3::y(),
                half: c.half_height,
                radius: c.radius,
            },
            Primitive::Capsule(c) => Core {
                axis: to_na(c.segment.b - c.segment.a).normalize(),
                half: (c.segment.b - c.segment.a).length() / 2.0,
                radius: c.radius,
            },
            _ => Core {
                axis: Vector3::z(),
                half: 0.0,
                radius: bounding,
            },
        }
    }

    fn ends(&self, iso: &IsometryMatrix3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let c = iso.translation.vector;
        let d = iso.rotation * self.axis * self.half;
        (c - d, c + d)
    }
}

/// The distance between segments `[p1, q1]` and `[p2, q2]` (closest points, clamped).
fn segment_distance(
    (p1, q1): (Vector3<f64>, Vector3<f64>),
    (p2, q2): (Vector3<f64>, Vector3<f64>),
) -> f64 {
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let eps = 1e-18;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > eps {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p1 + d1 * s) - (p2 + d2 * t)).norm()
}

/// One obstacle.
#[derive(Debug, Clone, Copy)]
struct Fixed {
    shape: Primitive,
    pose: Pose,
    /// Its core segment (world) and radius, for the lower bounds.
    ends: (Vector3<f64>, Vector3<f64>),
    core_radius: f64,
    /// A box: the world-to-box transform and the half extents (point-box lower bound).
    cuboid: Option<(IsometryMatrix3<f64>, Vector3<f64>)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Other {
    Shape(usize),
    Obstacle(usize),
    Floor,
}

#[derive(Debug, Clone, Copy)]
struct Pair {
    shape: usize,
    other: Other,
    /// Lower bound of the distance at the last update (bounding spheres).
    bound: f64,
    done: bool,
}

/// The arm's collision shapes, the obstacles, the floor, and the pairs to check between them.
///
/// ```
/// use selfmotion_kinematics::{Chain, LinkFrames};
/// use selfmotion_server::core::clearance::{Body, Clearance};
/// use selfmotion_server::core::config::ClearanceConfig;
///
/// let chain = Chain::iiwa7();
/// let mut clearance = Clearance::new(&chain, &ClearanceConfig::default(), &[]).unwrap();
/// let mut frames = LinkFrames::new(&chain);
/// chain.link_frames(&[0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0], &mut frames).unwrap();
/// let report = clearance.update(&chain, &frames);
/// let closest = report.closest.unwrap();
/// assert!(closest.distance > 0.05);
/// ```
#[derive(Debug, Clone)]
pub struct Clearance {
    shapes: Vec<LinkShape>,
    obstacles: Vec<Fixed>,
    floor: Option<f64>,
    pairs: Vec<Pair>,
    /// Slow distances: against obstacles and the floor, between links.
    slow: (f64, f64),
    link_names: Vec<String>,
    obstacle_names: Vec<String>,
    epa: EpaBuffer,
}

/// A preallocated EPA (its buffers are grown once, at construction).
struct EpaBuffer(EPA);

impl Clone for EpaBuffer {
    fn clone(&self) -> Self {
        EpaBuffer::warmed()
    }
}

impl std::fmt::Debug for EpaBuffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("EPA")
    }
}

impl EpaBuffer {
    /// An EPA whose buffers have grown on deep penetrations of round shapes (the most faces a
    /// query of these primitives builds), so later queries reuse them without allocating.
    fn warmed() -> Self {
        let mut epa = EPA::new();
        let shapes = [
            Primitive::Cylinder(Cylinder::new(0.1, 0.06)),
            Primitive::Capsule(Capsule::new_z(0.1, 0.05)),
            Primitive::Ball(Ball::new(0.07)),
            Primitive::Cuboid(Cuboid::new(Vector::new(0.3, 0.2, 0.02))),
        ];
        for (k, a) in shapes.iter().enumerate() {
            for b in &shapes {
                for step in 0..8 {
                    let angle = 0.37 * (step + k) as f64;
                    let rotation = parry3d_f64::math::Rotation::from_axis_angle(
                        Vector::new(angle.cos(), angle.sin(), 0.5).normalize(),
                        angle,
                    );
                    let pos12 =
                        Pose::from_parts(Vector::new(0.01 * step as f64, 0.003, 0.0), rotation);
                    let mut simplex = VoronoiSimplex::new();
                    simplex.reset(CsoPoint::from_shapes(
                        &pos12,
                        a.support(),
                        b.support(),
                        Vector::X,
                    ));
                    let r = gjk::closest_points(
                        &pos12,
                        a.support(),
                        b.support(),
                        1e3,
                        true,
                        &mut simplex,
                    );
                    if r == GJKResult::Intersection {
                        let _ = epa.closest_points(&pos12, a.support(), b.support(), &simplex);
                    }
                }
            }
        }
        EpaBuffer(epa)
    }
}

fn pose_of(iso: &IsometryMatrix3<f64>) -> Pose {
    let q = UnitQuaternion::from_rotation_matrix(&iso.rotation);
    let t = iso.translation.vector;
    Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        parry3d_f64::math::Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

fn to_na(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// Parry's cylinder axis (y) onto the URDF's (z).
fn y_to_z() -> IsometryMatrix3<f64> {
    IsometryMatrix3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2)
}

impl Clearance {
    /// The model of `chain`'s collision shapes, `obstacles` and (when configured) the floor.
    /// Self pairs are the links two or more joints apart, less `config.ignore_pairs`.
    pub fn new(
        chain: &Chain,
        config: &ClearanceConfig,
        obstacles: &[ObstacleConfig],
    ) -> Result<Self, ClearanceError> {
        let mut link_names = vec![chain.base_link().to_owned()];
        link_names.extend(chain.link_names().map(str::to_owned));
        let mut shapes = Vec::new();
        for s in chain.collision_shapes() {
            let Some((shape, rotate)) = Primitive::of(&s.geometry) else {
                let filename = match &s.geometry {
                    CollisionGeometry::Mesh { filename } => filename.clone(),
                    other => format!("{other:?}"),
                };
                return Err(ClearanceError::MeshCollision {
                    link: link_names[s.link].clone(),
                    filename,
                });
            };
            let radius = s.geometry.bounding_radius().unwrap_or(0.0);
            shapes.push(LinkShape {
                link: s.link,
                origin: if rotate {
                    s.origin * y_to_z()
                } else {
                    s.origin
                },
                shape,
                radius,
                core: Core::of(&shape, radius),
                pose: Pose::IDENTITY,
                center: Vector3::zeros(),
                ends: (Vector3::zeros(), Vector3::zeros()),
            });
        }
        if obstacles.len() > MAX_OBSTACLES {
            return Err(ClearanceError::TooManyObstacles(obstacles.len()));
        }
        let fixed: Vec<Fixed> = obstacles
            .iter()
            .map(|o| {
                let geometry = obstacle_geometry(o);
                let (shape, rotate) = Primitive::of(&geometry).expect("obstacles are primitives");
                let iso = o.pose();
                let iso = if rotate { iso * y_to_z() } else { iso };
                let radius = geometry.bounding_radius().unwrap_or(0.0);
                let core = Core::of(&shape, radius);
                Fixed {
                    shape,
                    pose: pose_of(&iso),
                    ends: core.ends(&iso),
                    core_radius: core.radius,
                    cuboid: match shape {
                        Primitive::Cuboid(c) => Some((iso.inverse(), to_na(c.half_extents))),
                        _ => None,
                    },
                }
            })
            .collect();
        let mut ignored = Vec::new();
        for [x, y] in &config.ignore_pairs {
            let index = |name: &String| {
                link_names
                    .iter()
                    .position(|l| l == name)
                    .ok_or_else(|| ClearanceError::UnknownLink(name.clone()))
            };
            ignored.push((index(x)?, index(y)?));
        }
        // The links' chain positions: which of them are adjacent (one joint apart).
        let adjacent = |a: usize, b: usize| a.abs_diff(b) <= 1;
        let mut pairs = Vec::new();
        for (i, s) in shapes.iter().enumerate() {
            if config.self_collision {
                for (j, t) in shapes.iter().enumerate().skip(i + 1) {
                    let skip = adjacent(s.link, t.link)
                        || ignored.iter().any(|&(x, y)| {
                            (x, y) == (s.link, t.link) || (y, x) == (s.link, t.link)
                        });
                    if !skip {
                        pairs.push(Pair {
                            shape: i,
                            other: Other::Shape(j),
                            bound: 0.0,
                            done: false,
                        });
                    }
                }
            }
            // The base link cannot move relative to the floor or the obstacles.
            if s.link == 0 {
                continue;
            }
            for k in 0..fixed.len() {
                pairs.push(Pair {
                    shape: i,
                    other: Other::Obstacle(k),
                    bound: 0.0,
                    done: false,
                });
            }
            if config.floor {
                pairs.push(Pair {
                    shape: i,
                    other: Other::Floor,
                    bound: 0.0,
                    done: false,
                });
            }
        }
        Ok(Clearance {
            shapes,
            obstacles: fixed,
            floor: config.floor.then_some(config.floor_height),
            pairs,
            // With the avoidance task on, pairs are reported out to where it acts.
            slow: (
                if config.avoidance {
                    config.slow_distance.max(config.avoidance_distance)
                } else {
                    config.slow_distance
                },
                config.self_slow_distance,
            ),
            link_names,
            obstacle_names: obstacles.iter().map(|o| o.name.clone()).collect(),
            epa: EpaBuffer::warmed(),
        })
    }

    /// The name of a body: a link name, an obstacle's name or `"floor"`.
    pub fn body_name(&self, body: Body) -> &str {
        match body {
            Body::Link(i) => self.link_names.get(usize::from(i)).map_or("?", |s| s),
            Body::Obstacle(k) => self.obstacle_names.get(usize::from(k)).map_or("?", |s| s),
            Body::Floor => "floor",
        }
    }

    /// Number of pairs checked every cycle.
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// The distances at the link `frames` of `chain` (from [`Chain::link_frames`]). Never
    /// allocates.
    pub fn update(&mut self, chain: &Chain, frames: &LinkFrames) -> ClearanceReport {
        let mut report = ClearanceReport::EMPTY;
        let links = frames.as_slice();
        for s in &mut self.shapes {
            let link = if s.link == 0 {
                IsometryMatrix3::identity()
            } else {
                links[s.link - 1]
            };
            let iso = link * s.origin;
            s.pose = pose_of(&iso);
            s.center = iso.translation.vector;
            s.ends = s.core.ends(&iso);
        }
        for p in &mut self.pairs {
            let s = &self.shapes[p.shape];
            // Lower bounds from the capsules holding the shapes (a box obstacle: the distance
            // of the shape's bounding sphere to the box).
            p.bound = match p.other {
                Other::Shape(j) => {
                    let t = &self.shapes[j];
                    segment_distance(s.ends, t.ends) - s.core.radius - t.core.radius
                }
                Other::Obstacle(k) => {
                    let o = &self.obstacles[k];
                    match &o.cuboid {
                        Some((inverse, half)) => {
                            let local = inverse * nalgebra::Point3::from(s.center);
                            let outside = local.coords.abs() - half;
                            outside.sup(&Vector3::zeros()).norm() - s.radius
                        }
                        None => segment_distance(s.ends, o.ends) - s.core.radius - o.core_radius,
                    }
                }
                Other::Floor => {
                    s.ends.0.z.min(s.ends.1.z) - s.core.radius - self.floor.unwrap_or(0.0)
                }
            };
            p.done = false;
        }
        let mut best = f64::INFINITY;
        // Every pair that may be nearer than its slow distance.
        for i in 0..self.pairs.len() {
            let slow = match self.pairs[i].other {
                Other::Shape(_) => self.slow.1,
                _ => self.slow.0,
            };
            if self.pairs[i].bound < slow {
                // GJK gives up early on a pair farther than the slow distance.
                if let Some(p) = self.exact(chain, frames, i, slow) {
                    self.pairs[i].done = true;
                    if p.distance < slow {
                        report.push_near(p);
                    }
                    if p.distance < best {
                        best = p.distance;
                        report.closest = Some(p);
                    }
                }
            }
        }
        // Then the smallest distance, if it is farther: best-first over the bounds.
        loop {
            let next = self
                .pairs
                .iter()
                .enumerate()
                .filter(|(_, p)| !p.done && p.bound < best)
                .min_by(|x, y| x.1.bound.total_cmp(&y.1.bound))
                .map(|(i, _)| i);
            let Some(i) = next else { break };
            self.pairs[i].done = true;
            if let Some(p) = self.exact(chain, frames, i, best)
                && p.distance < best
            {
                best = p.distance;
                report.closest = Some(p);
            }
        }
        report
    }

    /// The exact distance of pair `i`, `None` when it is farther than `limit` (m).
    fn exact(
        &mut self,
        chain: &Chain,
        frames: &LinkFrames,
        i: usize,
        limit: f64,
    ) -> Option<Proximity> {
        let pair = self.pairs[i];
        let s = self.shapes[pair.shape];
        let a = Body::Link(s.link as u8);
        let (b, point_a, point_b, normal) = match pair.other {
            Other::Floor => {
                let h = self.floor.unwrap_or(0.0);
                let lowest = s.shape.support().support_point(&s.pose, -Vector::Z);
                let pa = to_na(lowest);
                (Body::Floor, pa, Vector3::new(pa.x, pa.y, h), Vector3::z())
            }
            Other::Shape(j) => {
                let t = self.shapes[j];
                let (pa, pb, n) = self.convex(&s.pose, &s.shape, &t.pose, &t.shape, limit)?;
                (Body::Link(t.link as u8), pa, pb, n)
            }
            Other::Obstacle(k) => {
                let o = self.obstacles[k];
                let (pa, pb, n) = self.convex(&s.pose, &s.shape, &o.pose, &o.shape, limit)?;
                (Body::Obstacle(k as u8), pa, pb, n)
            }
        };
        let distance = match pair.other {
            Other::Floor => point_a.z - point_b.z,
            _ => (point_a - point_b).dot(&normal),
        };
        let mut gradient = point_gradient(chain, frames, s.link, &point_a, &normal);
        if let Other::Shape(j) = pair.other {
            gradient -= point_gradient(chain, frames, self.shapes[j].link, &point_b, &normal);
        }
        Some(Proximity {
            a,
            b,
            distance,
            point_a,
            point_b,
            normal,
            gradient,
        })
    }

    /// Witness points (base frame) and the unit direction from `b` towards `a`; `None` when the
    /// shapes are farther apart than `limit`.
    fn convex(
        &mut self,
        pose_a: &Pose,
        a: &Primitive,
        pose_b: &Pose,
        b: &Primitive,
        limit: f64,
    ) -> Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
        let pos12 = pose_a.inverse() * *pose_b;
        let dir = pos12.translation.try_normalize().unwrap_or(Vector::X);
        let mut simplex = VoronoiSimplex::new();
        simplex.reset(CsoPoint::from_shapes(&pos12, a.support(), b.support(), dir));
        let limit = if limit.is_finite() {
            limit.max(0.0)
        } else {
            1e3
        };
        let result =
            gjk::closest_points(&pos12, a.support(), b.support(), limit, true, &mut simplex);
        let local = match result {
            GJKResult::ClosestPoints(p1, p2, n) => Some((p1, p2, n)),
            GJKResult::Intersection => {
                self.epa
                    .0
                    .closest_points(&pos12, a.support(), b.support(), &simplex)
            }
            GJKResult::NoIntersection(_) => return None,
            GJKResult::Proximity(_) => None,
        };
        Some(match local {
            Some((p1, p2, n1)) => (
                to_na(*pose_a * p1),
                to_na(*pose_a * p2),
                // n1 points from a towards b.
                to_na(pose_a.rotation * -n1),
            ),
            None => {
                // Touching at a point (or a degenerate query): the centres give the direction.
                let ca = to_na(pose_a.translation);
                let cb = to_na(pose_b.translation);
                let n = (ca - cb).try_normalize(1e-12).unwrap_or_else(Vector3::z);
                (ca, ca, n)
            }
        })
    }
}

/// `gᵀ` with `g · q̇` = the speed of `point` (on link `link`, numbered as
/// [`CollisionShape::link`](selfmotion_kinematics::CollisionShape::link)) along `normal`.
fn point_gradient(
    chain: &Chain,
    frames: &LinkFrames,
    link: usize,
    point: &Vector3<f64>,
    normal: &Vector3<f64>,
) -> JointVector {
    let mut g = JointVector::zeros();
    let links = frames.as_slice();
    for (k, frame) in links.iter().enumerate().take(link) {
        if let (Some(axis), Some(j)) = (chain.segment_axis(k), chain.segment_joint_index(k)) {
            let z = frame.rotation * axis;
            g[j] = z.cross(&(point - frame.translation.vector)).dot(normal);
        }
    }
    g
}
