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
//!
//! The module by concern: `distances` (the model and its per-cycle distances), `approach`
//! (scaling an approach between the slow and the stop distance, and the guard after shaping),
//! `escape` (the slow motion away after a contact) and `avoidance` (the optional null-space task
//! that moves links away).

mod approach;
mod avoidance;
mod distances;
mod escape;

use nalgebra::Vector3;
use selfmotion_kinematics::JointVector;
use thiserror::Error;

pub use approach::{ApproachLimit, ApproachPolicy, hold_stop_distance, limit_approach};
pub use avoidance::avoidance_velocity;
pub use distances::{Clearance, obstacle_geometry};
pub use escape::cap_escape_speed;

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

    pub(super) fn push_near(&mut self, p: Proximity) {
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
