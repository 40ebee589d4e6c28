//! Clearance: distances from the arm's collision shapes to the floor, to the configured obstacles
//! and to its own non-adjacent links, every cycle, and the speed scaling that keeps the arm from
//! reaching them.
//!
//! [`Clearance::update`] places the URDF collision shapes ([`Chain::collision_shapes`]) at the
//! link frames of the command, skips pairs whose bounding spheres are farther apart than the slow
//! distance (unless they may hold the smallest distance), and asks parry3d-f64 (rapier's geometry
//! library) for exact distances: GJK for separated shapes, EPA (a preallocated instance, so the
//! query does not allocate) for penetrating ones, a support point for the floor. Every pair
//! closer than the slow distance becomes a [`Proximity`] with its witness points, its direction
//! and the joint-space gradient of its distance. [`limit_approach`] then scales a joint step so
//! that no pair approaches faster than its distance allows (down to zero at the stop distance)
//! while motion that increases every distance passes unchanged.
//!
//! Allocation-free after construction and deterministic (the same joints give the same bits).

use nalgebra::{IsometryMatrix3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, SupportMap};
use selfmotion_kinematics::{Chain, CollisionGeometry, JointVector, LinkFrames};
use thiserror::Error;

use super::config::{ClearanceConfig, ObstacleConfig, ObstacleShape};

/// Most pairs closer than the slow distance a report keeps (the closest ones).
pub const MAX_NEAR: usize = 16;
/// A pair this close above its stop distance counts as stopped there, m (the approach scaling
/// only ever brings it there asymptotically).
pub const STOP_BAND: f64 = 5e-4;
/// Most obstacles a scene may hold.
pub const MAX_OBSTACLES: usize = 64;

/// One side of a distance pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Body {
    /// A link of the arm: 0 = the base link, `k + 1` = [`Chain::link_names`]`[k]`.
    Link(u8),
    /// The configured obstacle with this index (`[[obstacles]]` order).
    Obstacle(u8),
    /// The floor (the plane z = `clearance.floor_height`).
    Floor,
}

impl Body {
    /// First wire code of an obstacle (`Obstacle(k)` is `OBSTACLE_CODE + k`).
    pub const OBSTACLE_CODE: u32 = 100;
    /// Wire code of the floor.
    pub const FLOOR_CODE: u32 = 200;
    /// Wire code of "no body" (no pair to report).
    pub const NONE_CODE: u32 = u32::MAX;

    /// The number used on the wire: links 0–99, obstacles 100–199, the floor 200.
    pub fn code(self) -> u32 {
        match self {
            Body::Link(i) => u32::from(i),
            Body::Obstacle(k) => Self::OBSTACLE_CODE + u32::from(k),
            Body::Floor => Self::FLOOR_CODE,
        }
    }

    /// The body with wire number `code`, if it names one.
    ///
    /// ```
    /// use selfmotion_server::core::clearance::Body;
    /// assert_eq!(Body::from_code(Body::Obstacle(2).code()), Some(Body::Obstacle(2)));
    /// assert_eq!(Body::from_code(Body::NONE_CODE), None);
    /// ```
    pub fn from_code(code: u32) -> Option<Body> {
        match code {
            0..=99 => Some(Body::Link(code as u8)),
            100..=199 => Some(Body::Obstacle((code - Self::OBSTACLE_CODE) as u8)),
            200 => Some(Body::Floor),
            _ => None,
        }
    }
}

impl std::fmt::Display for Body {
    /// `"link 3"` (0 = the base link), `"obstacle 1"` (`[[obstacles]]` order) or `"floor"`.
    ///
    /// ```
    /// use selfmotion_server::core::clearance::Body;
    /// assert_eq!(Body::Link(3).to_string(), "link 3");
    /// assert_eq!(Body::Floor.to_string(), "floor");
    /// ```
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Body::Link(i) => write!(f, "link {i}"),
            Body::Obstacle(k) => write!(f, "obstacle {k}"),
            Body::Floor => f.write_str("floor"),
        }
    }
}

/// How close a pair of bodies is, at the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proximity {
    /// The link (always a link of the arm).
    pub a: Body,
    /// The other body: a link, an obstacle or the floor.
    pub b: Body,
    /// Signed distance, m: negative when the shapes penetrate.
    pub distance: f64,
    /// Witness point on `a`, base frame.
    pub point_a: Vector3<f64>,
    /// Witness point on `b`, base frame.
    pub point_b: Vector3<f64>,
    /// Unit direction (base frame) in which moving `a`'s point away from `b` increases the distance.
    pub normal: Vector3<f64>,
    /// The rate of the distance per unit joint motion: `ḋ = gradient · q̇` (first `dof` entries).
    pub gradient: JointVector,
}

impl Proximity {
    const NONE: Proximity = Proximity {
        a: Body::Link(0),
        b: Body::Floor,
        distance: f64::INFINITY,
        point_a: Vector3::new(0.0, 0.0, 0.0),
        point_b: Vector3::new(0.0, 0.0, 0.0),
        normal: Vector3::new(0.0, 0.0, 1.0),
        gradient: JointVector::from_array_storage(nalgebra::ArrayStorage([[0.0; 8]])),
    };
}

/// The distances of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceReport {
    /// The pair with the smallest distance (`None` when there is nothing to be near: no
    /// obstacle, no floor, no self pair).
    pub closest: Option<Proximity>,
    near: [Proximity; MAX_NEAR],
    near_len: usize,
}

impl ClearanceReport {
    /// A report with no pair.
    pub const EMPTY: ClearanceReport = ClearanceReport {
        closest: None,
        near: [Proximity::NONE; MAX_NEAR],
        near_len: 0,
    };

    /// The pairs closer than the slow distance (at most [`MAX_NEAR`], the closest kept).
    pub fn near(&self) -> &[Proximity] {
        &self.near[..self.near_len]
    }

    /// The smallest distance, m (+∞ when there is no pair).
    pub fn min_distance(&self) -> f64 {
        self.closest.map_or(f64::INFINITY, |p| p.distance)
    }

    fn push_near(&mut self, p: Proximity) {
        if self.near_len < MAX_NEAR {
            self.near[self.near_len] = p;
            self.near_len += 1;
        } else if let Some((i, far)) = self
            .near
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.distance.total_cmp(&y.1.distance))
            && far.distance > p.distance
        {
            self.near[i] = p;
        }
    }
}

/// Why a clearance model could not be built.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ClearanceError {
    /// A link's collision element is a mesh; only primitives are supported.
    #[error(
        "link `{link}`: collision mesh `{filename}` is not supported (use box, sphere, cylinder or capsule)"
    )]
    MeshCollision {
        /// The link.
        link: String,
        /// The mesh file.
        filename: String,
    },
    /// More obstacles than [`MAX_OBSTACLES`].
    #[error("{0} obstacles; at most {MAX_OBSTACLES} are supported")]
    TooManyObstacles(usize),
    /// A pair to ignore names a link that is not on the chain.
    #[error("clearance.ignore_pairs: unknown link `{0}`")]
    UnknownLink(String),
}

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

/// The avoidance task's joint velocity (rad/s, before any projection): for every link near an
/// obstacle or the floor within `avoidance_distance`, the least joint motion that moves it away
/// at a speed growing linearly from 0 there to `avoidance_speed` at the stop distance.
pub fn avoidance_velocity(near: &[Proximity], config: &ClearanceConfig) -> JointVector {
    let mut v = JointVector::zeros();
    let reach = config.avoidance_distance;
    let stop = config.stop_distance;
    for p in near {
        if matches!(p.b, Body::Link(_)) || p.distance >= reach {
            continue;
        }
        let g2 = p.gradient.norm_squared();
        if g2 > 1e-12 {
            let speed = config.avoidance_speed * ((reach - p.distance) / (reach - stop)).min(1.0);
            v += p.gradient * (speed / g2);
        }
    }
    v
}

/// After a contact: scales `dq` (a step over `dt`) so that no joint moves faster than `factor`
/// of its velocity limit and the flange no faster than `factor · cartesian_speed`.
pub fn cap_escape_speed(
    dq: &mut JointVector,
    chain: &Chain,
    jacobian: &selfmotion_kinematics::Jacobian,
    dt: f64,
    factor: f64,
    cartesian_speed: f64,
) {
    // The joint limits at `factor` of their speed are those of a period `factor · dt`.
    crate::core::limits::scale_to_velocity_limits(dq, chain, factor * dt);
    let linear = jacobian.apply(dq).fixed_rows::<3>(0).norm();
    let max = factor * cartesian_speed * dt;
    if linear > max {
        *dq *= max / linear;
    }
}

/// What [`limit_approach`] did to a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ApproachLimit {
    /// The pair whose approach was limited most (relative to the request), if any was.
    pub limited: Option<(Body, Body)>,
    /// Whether a pair at (or inside) the stop distance blocked an approach.
    pub stopped: bool,
}

/// How [`limit_approach`] takes out an approach.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApproachPolicy {
    /// Remove only the approaching component along each pair's gradient (end-effector control
    /// with `clearance.slide`: the flange may slide along an obstacle).
    Project,
    /// Scale the whole step (the default; in null-space control it keeps the motion a
    /// self-motion, so the flange stays where it is).
    Scale,
}

/// Limits the joint step `dq` so that no pair in `near` approaches faster than its distance
/// allows: the approach rate a pair asks for is scaled by `(d − stop) / (slow − stop)` (0 at and
/// inside the stop distance, 1 at the slow distance; the distances of
/// [`ClearanceConfig::thresholds`]) and never brings it past the stop distance to first order. A
/// step that increases (or keeps) every distance passes unchanged.
///
/// ```
/// use selfmotion_kinematics::JointVector;
/// use selfmotion_server::core::clearance::{limit_approach, ApproachPolicy};
/// use selfmotion_server::core::config::ClearanceConfig;
/// let mut dq = JointVector::zeros();
/// dq[0] = 0.01;
/// // No pair near: nothing changes.
/// let limit = limit_approach(&mut dq, &[], &ClearanceConfig::default(), ApproachPolicy::Project);
/// assert_eq!(dq[0], 0.01);
/// assert!(limit.limited.is_none());
/// ```
pub fn limit_approach(
    dq: &mut JointVector,
    near: &[Proximity],
    config: &ClearanceConfig,
    policy: ApproachPolicy,
) -> ApproachLimit {
    let mut result = ApproachLimit::default();
    if near.is_empty() {
        return result;
    }
    // The approach each pair may make this step (≥ 0), from the request.
    let mut allowed = [0.0; MAX_NEAR];
    let mut worst = f64::INFINITY;
    for (k, p) in near.iter().enumerate() {
        let (slow, stop) = config.thresholds(p.b);
        let rate = p.gradient.dot(dq);
        let scale = ((p.distance - stop) / (slow - stop)).clamp(0.0, 1.0);
        allowed[k] = (scale * (-rate).max(0.0)).min((p.distance - stop).max(0.0));
        if rate < 0.0 {
            let ratio = allowed[k] / -rate;
            if ratio < 1.0 - 1e-12 && ratio < worst {
                worst = ratio;
                result.limited = Some((p.a, p.b));
                result.stopped = p.distance <= stop + STOP_BAND;
            }
        }
    }
    if result.limited.is_none() {
        return result;
    }
    if policy == ApproachPolicy::Project {
        // Take out the excess approach along each gradient; a few sweeps settle pairs that
        // share joints.
        for _ in 0..3 {
            for (k, p) in near.iter().enumerate() {
                let g2 = p.gradient.norm_squared();
                let rate = p.gradient.dot(dq);
                if g2 > 1e-18 && rate < -allowed[k] {
                    *dq += p.gradient * ((-allowed[k] - rate) / g2);
                }
            }
        }
    }
    // Whatever is left (or the whole step, for `Scale`): one factor for all joints.
    let mut factor: f64 = 1.0;
    for (k, p) in near.iter().enumerate() {
        let rate = p.gradient.dot(dq);
        if rate < -allowed[k] - 1e-15 {
            factor = factor.min(allowed[k] / -rate);
        }
    }
    if factor < 1.0 {
        *dq *= factor.max(0.0);
    }
    result
}

/// The last guard after command shaping: scales `dq` so that, to first order, no pair in `near`
/// ends closer than its stop distance, unless it moves away. Returns whether it scaled.
pub fn hold_stop_distance(
    dq: &mut JointVector,
    near: &[Proximity],
    config: &ClearanceConfig,
) -> bool {
    let mut factor: f64 = 1.0;
    for p in near {
        let (_, stop) = config.thresholds(p.b);
        let rate = p.gradient.dot(dq);
        let room = (p.distance - stop).max(0.0);
        if rate < 0.0 && -rate > room {
            factor = factor.min(room / -rate);
        }
    }
    if factor < 1.0 {
        *dq *= factor;
        true
    } else {
        false
    }
}
