//! The robot model: a serial chain of joints between a base link and a tip link, read from URDF.

use std::path::Path;

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Unit, Vector3};

use crate::collision::{CollisionGeometry, CollisionShape, shapes_of};
use crate::error::ModelError;
use crate::limits::{JointKind, JointLimits};

/// The most movable joints a [`Chain`] may have. Fixed-size buffers of this length keep every
/// kinematics call free of heap allocation.
pub const MAX_DOF: usize = 8;

/// The KUKA LBR iiwa 7 R800 model shipped with selfmotion (`urdf/iiwa7.urdf`), embedded in the
/// binary so that no path is needed.
pub const IIWA7_URDF: &str = include_str!("../../../urdf/iiwa7.urdf");

/// Default base link of a chain.
pub const DEFAULT_BASE: &str = "link_0";
/// Default tip (flange) link of a chain.
pub const DEFAULT_TIP: &str = "link_ee";

/// One movable joint of a chain, as the user sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// The link this joint moves.
    pub child_link: String,
    /// Revolute or continuous.
    pub kind: JointKind,
    /// Unit rotation axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position, velocity and effort limits (SI units, radians).
    pub limits: JointLimits,
}

/// How a segment's joint rotates; axis-aligned axes get a cheaper update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Axis {
    /// About ±x (the sign is +1 or −1).
    X(f64),
    /// About ±y.
    Y(f64),
    /// About ±z.
    Z(f64),
    /// About any other unit axis.
    General(Unit<Vector3<f64>>),
}

impl Axis {
    fn new(v: Vector3<f64>) -> Self {
        let u = v.normalize();
        let eps = 1e-12;
        if (u.x.abs() - 1.0).abs() < eps {
            Axis::X(u.x.signum())
        } else if (u.y.abs() - 1.0).abs() < eps {
            Axis::Y(u.y.signum())
        } else if (u.z.abs() - 1.0).abs() < eps {
            Axis::Z(u.z.signum())
        } else {
            Axis::General(Unit::new_unchecked(u))
        }
    }

    /// The unit axis as a vector.
    pub(crate) fn vector(&self) -> Vector3<f64> {
        match *self {
            Axis::X(s) => Vector3::new(s, 0.0, 0.0),
            Axis::Y(s) => Vector3::new(0.0, s, 0.0),
            Axis::Z(s) => Vector3::new(0.0, 0.0, s),
            Axis::General(u) => u.into_inner(),
        }
    }

    /// `r · Rot(axis, angle)`, written out for the axis-aligned cases.
    #[inline]
    pub(crate) fn rotate(&self, r: &mut Rotation3<f64>, angle: f64) {
        let m = r.matrix_mut_unchecked();
        let rotate_pair = |m: &mut nalgebra::Matrix3<f64>, a: usize, b: usize, angle: f64| {
            let (s, c) = angle.sin_cos();
            for i in 0..3 {
                let ca = m[(i, a)];
                let cb = m[(i, b)];
                m[(i, a)] = ca * c + cb * s;
                m[(i, b)] = cb * c - ca * s;
            }
        };
        match *self {
            Axis::X(sign) => rotate_pair(m, 1, 2, sign * angle),
            Axis::Y(sign) => rotate_pair(m, 2, 0, sign * angle),
            Axis::Z(sign) => rotate_pair(m, 0, 1, sign * angle),
            Axis::General(u) => {
                let rot = Rotation3::from_axis_angle(&u, angle);
                *m *= rot.matrix();
            }
        }
    }
}

/// One step of the chain: a joint (movable or fixed) and the link it carries.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Segment {
    /// Joint origin relative to the parent link frame.
    pub(crate) origin: IsometryMatrix3<f64>,
    /// Whether `origin`'s rotation is the identity (the common case), to skip a product.
    pub(crate) origin_is_translation: bool,
    /// Rotation axis for movable joints, `None` for fixed joints.
    pub(crate) axis: Option<Axis>,
    /// Index into the joint vector for movable joints.
    pub(crate) joint_index: usize,
    /// Name of the child link.
    pub(crate) link: String,
    /// Name of the joint.
    pub(crate) joint: String,
}

/// A serial kinematic chain from a base link to a tip link: the model every kinematics call runs on.
///
/// ```
/// use selfmotion_kinematics::Chain;
/// let chain = Chain::iiwa7();
/// assert_eq!(chain.dof(), 7);
/// assert_eq!(chain.joints()[3].name, "A4");
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    robot_name: String,
    base: String,
    tip: String,
    segments: Vec<Segment>,
    joints: Vec<Joint>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    velocity: Vec<f64>,
    effort: Vec<f64>,
    collision: Vec<CollisionShape>,
    urdf: String,
}

impl Chain {
    /// The embedded KUKA LBR iiwa 7 from `link_0` to `link_ee`.
    pub fn iiwa7() -> Self {
        Self::from_urdf_str(IIWA7_URDF, DEFAULT_BASE, DEFAULT_TIP)
            .expect("the embedded iiwa7 URDF is valid (tested)")
    }

    /// Reads a chain from a URDF file between the named base and tip links.
    pub fn from_urdf_file(
        path: impl AsRef<Path>,
        base: &str,
        tip: &str,
    ) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ModelError::Parse(format!("{}: {e}", path.display())))?;
        Self::from_urdf_str(&text, base, tip)
    }

    /// Reads a chain from URDF text between the named base and tip links.
    ///
    /// Links and joints off the chain are ignored. Every joint on the chain must be revolute,
    /// continuous or fixed; revolute joints need finite `lower < upper` and a positive velocity
    /// limit, continuous joints a positive velocity limit.
    pub fn from_urdf_str(urdf: &str, base: &str, tip: &str) -> Result<Self, ModelError> {
        let robot =
            urdf_rs::read_from_string(urdf).map_err(|e| ModelError::Parse(e.to_string()))?;
        for link in [base, tip] {
            if !robot.links.iter().any(|l| l.name == link) {
                return Err(ModelError::UnknownLink {
                    link: link.to_owned(),
                });
            }
        }
        // Walk from the tip towards the base through each link's parent joint.
        let mut chain_joints = Vec::new();
        let mut current = tip.to_owned();
        while current != base {
            let parent = robot.joints.iter().find(|j| j.child.link == current);
            match parent {
                Some(j) if chain_joints.len() <= robot.joints.len() => {
                    chain_joints.push(j);
                    current = j.parent.link.clone();
                }
                _ => {
                    return Err(ModelError::BrokenChain {
                        base: base.to_owned(),
                        tip: tip.to_owned(),
                        at: current,
                    });
                }
            }
        }
        chain_joints.reverse();

        let mut segments = Vec::with_capacity(chain_joints.len());
        let mut joints = Vec::new();
        for j in chain_joints {
            let xyz = j.origin.xyz.0;
            let rpy = j.origin.rpy.0;
            if xyz.iter().chain(rpy.iter()).any(|v| !v.is_finite()) {
                return Err(ModelError::InvalidOrigin {
                    joint: j.name.clone(),
                });
            }
            let rotation = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
            let origin =
                IsometryMatrix3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rotation);
            let origin_is_translation = rpy == [0.0; 3];
            let axis = match j.joint_type {
                urdf_rs::JointType::Fixed => None,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    let a = j.axis.xyz.0;
                    let v = Vector3::new(a[0], a[1], a[2]);
                    if !v.iter().all(|x| x.is_finite()) || v.norm() < 1e-9 {
                        return Err(ModelError::InvalidAxis {
                            joint: j.name.clone(),
                            axis: a,
                        });
                    }
                    let kind = if j.joint_type == urdf_rs::JointType::Revolute {
                        JointKind::Revolute
                    } else {
                        JointKind::Continuous
                    };
                    let limits = JointLimits::from_urdf(&j.name, kind, &j.limit)?;
                    let axis = Axis::new(v);
                    joints.push(Joint {
                        name: j.name.clone(),
                        child_link: j.child.link.clone(),
                        kind,
                        axis: axis.vector(),
                        limits,
                    });
                    Some(axis)
                }
                ref other => {
                    return Err(ModelError::UnsupportedJoint {
                        joint: j.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    });
                }
            };
            segments.push(Segment {
                origin,
                origin_is_translation,
                axis,
                joint_index: joints.len().saturating_sub(1),
                link: j.child.link.clone(),
                joint: j.name.clone(),
            });
        }
        if joints.is_empty() {
            return Err(ModelError::NoJoints {
                base: base.to_owned(),
                tip: tip.to_owned(),
            });
        }
        if joints.len() > MAX_DOF {
            return Err(ModelError::TooManyJoints {
                dof: joints.len(),
                max: MAX_DOF,
            });
        }
        let mut collision = Vec::new();
        for (index, name) in std::iter::once(base)
            .chain(segments.iter().map(|s| s.link.as_str()))
            .enumerate()
        {
            if let Some(link) = robot.links.iter().find(|l| l.name == name) {
                for shape in shapes_of(link, index) {
                    let finite = shape
                        .origin
                        .translation
                        .vector
                        .iter()
                        .all(|v| v.is_finite())
                        && shape.origin.rotation.matrix().iter().all(|v| v.is_finite());
                    let valid = match &shape.geometry {
                        CollisionGeometry::Mesh { .. } => true,
                        g => {
                            g.bounding_radius()
                                .is_some_and(|r| r.is_finite() && r > 0.0)
                                && sizes_positive(g)
                        }
                    };
                    if !(finite && valid) {
                        return Err(ModelError::InvalidCollision {
                            link: name.to_owned(),
                        });
                    }
                    collision.push(shape);
                }
            }
        }
        Ok(Chain {
            robot_name: robot.name.clone(),
            base: base.to_owned(),
            tip: tip.to_owned(),
            lower: joints.iter().map(|j| j.limits.lower).collect(),
            upper: joints.iter().map(|j| j.limits.upper).collect(),
            velocity: joints.iter().map(|j| j.limits.velocity).collect(),
            effort: joints.iter().map(|j| j.limits.effort).collect(),
            segments,
            joints,
            collision,
            urdf: urdf.to_owned(),
        })
    }

    /// Number of movable joints (the length of every joint vector).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The `<robot name>` of the URDF.
    pub fn robot_name(&self) -> &str {
        &self.robot_name
    }

    /// The base link name.
    pub fn base_link(&self) -> &str {
        &self.base
    }

    /// The tip (flange) link name.
    pub fn tip_link(&self) -> &str {
        &self.tip
    }

    /// The movable joints, base to tip.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Names of the links whose frames [`Chain::link_frames`](crate::Chain::link_frames) computes,
    /// base to tip (the base link itself is not included: its frame is the identity).
    pub fn link_names(&self) -> impl ExactSizeIterator<Item = &str> {
        self.segments.iter().map(|s| s.link.as_str())
    }

    /// Names of all joints on the chain, fixed ones included, in the order of
    /// [`Chain::link_names`].
    pub fn segment_joint_names(&self) -> impl ExactSizeIterator<Item = &str> {
        self.segments.iter().map(|s| s.joint.as_str())
    }

    /// Number of link frames [`Chain::link_frames`](crate::Chain::link_frames) computes.
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }

    /// Origin of segment `i` (the joint before link [`Chain::link_names`]`[i]`) in its parent link's frame.
    pub fn segment_origin(&self, i: usize) -> Option<IsometryMatrix3<f64>> {
        self.segments.get(i).map(|s| s.origin)
    }

    /// Unit rotation axis of segment `i` in its joint frame, `None` for a fixed joint (or no segment).
    pub fn segment_axis(&self, i: usize) -> Option<Vector3<f64>> {
        self.segments
            .get(i)
            .and_then(|s| s.axis.map(|a| a.vector()))
    }

    /// Index into the joint vector of segment `i`, `None` for a fixed joint (or no segment).
    pub fn segment_joint_index(&self, i: usize) -> Option<usize> {
        self.segments
            .get(i)
            .and_then(|s| s.axis.map(|_| s.joint_index))
    }

    /// Lower position limits, radians (−∞ for continuous joints).
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// Upper position limits, radians (+∞ for continuous joints).
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// Velocity limits, rad/s.
    pub fn velocity_limits(&self) -> &[f64] {
        &self.velocity
    }

    /// Effort limits, N·m.
    pub fn effort_limits(&self) -> &[f64] {
        &self.effort
    }

    /// The collision elements of the base link and of every link on the chain, base to tip.
    ///
    /// ```
    /// use selfmotion_kinematics::{Chain, CollisionGeometry};
    /// let chain = Chain::iiwa7();
    /// // link_0 … link_7 carry one cylinder each; the flange frame has none.
    /// assert_eq!(chain.collision_shapes().len(), 8);
    /// assert!(matches!(chain.collision_shapes()[0].geometry, CollisionGeometry::Cylinder { .. }));
    /// ```
    pub fn collision_shapes(&self) -> &[CollisionShape] {
        &self.collision
    }

    /// The URDF text this chain was read from.
    pub fn urdf(&self) -> &str {
        &self.urdf
    }

    pub(crate) fn segments(&self) -> &[Segment] {
        &self.segments
    }
}

/// Whether every size of a primitive is finite and positive.
fn sizes_positive(g: &CollisionGeometry) -> bool {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    match *g {
        CollisionGeometry::Box { half_extents } => half_extents.iter().all(|v| ok(*v)),
        CollisionGeometry::Sphere { radius } => ok(radius),
        CollisionGeometry::Cylinder { radius, length } => ok(radius) && ok(length),
        CollisionGeometry::Capsule { radius, length } => {
            ok(radius) && length.is_finite() && length >= 0.0
        }
        CollisionGeometry::Mesh { .. } => true,
    }
}
