//! The links' collision geometry, read from the URDF `<collision>` elements: the one description
//! the clearance check and the simulated arm both use.

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};

/// A collision primitive in its own frame. Cylinders and capsules run along their frame's z axis
/// (the URDF convention).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum CollisionGeometry {
    /// A box centred on the frame origin.
    Box {
        /// Half the edge lengths along x, y and z, m.
        half_extents: [f64; 3],
    },
    /// A sphere centred on the frame origin.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// A cylinder centred on the frame origin, along z.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Length along z, m.
        length: f64,
    },
    /// A capsule (a cylinder of `length` with hemispherical caps) centred on the origin, along z.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Length of the cylindrical part along z, m.
        length: f64,
    },
    /// A mesh (kept so that a user of the geometry can refuse it by name).
    Mesh {
        /// The mesh file named in the URDF.
        filename: String,
    },
}

impl CollisionGeometry {
    /// The radius of the smallest sphere about the frame origin that holds the shape, m (`None`
    /// for a mesh).
    pub fn bounding_radius(&self) -> Option<f64> {
        match *self {
            CollisionGeometry::Box { half_extents: h } => {
                Some((h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt())
            }
            CollisionGeometry::Sphere { radius } => Some(radius),
            CollisionGeometry::Cylinder { radius, length } => {
                Some((radius * radius + length * length / 4.0).sqrt())
            }
            CollisionGeometry::Capsule { radius, length } => Some(radius + length / 2.0),
            CollisionGeometry::Mesh { .. } => None,
        }
    }
}

/// One collision element of a link on the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionShape {
    /// The link it belongs to: 0 = the base link, `k + 1` = link [`Chain::link_names`]`[k]`
    /// (whose pose is [`LinkFrames::as_slice`]`[k]`).
    ///
    /// [`Chain::link_names`]: crate::Chain::link_names
    /// [`LinkFrames::as_slice`]: crate::LinkFrames::as_slice
    pub link: usize,
    /// The shape's frame in the link frame.
    pub origin: IsometryMatrix3<f64>,
    /// The shape.
    pub geometry: CollisionGeometry,
}

/// The collision elements of `link` (numbered as in [`CollisionShape::link`]).
pub(crate) fn shapes_of(link: &urdf_rs::Link, index: usize) -> Vec<CollisionShape> {
    link.collision
        .iter()
        .map(|c| {
            let xyz = c.origin.xyz.0;
            let rpy = c.origin.rpy.0;
            let origin = IsometryMatrix3::from_parts(
                Translation3::from(Vector3::new(xyz[0], xyz[1], xyz[2])),
                Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            );
            let geometry = match &c.geometry {
                urdf_rs::Geometry::Box { size } => CollisionGeometry::Box {
                    half_extents: [size.0[0] / 2.0, size.0[1] / 2.0, size.0[2] / 2.0],
                },
                urdf_rs::Geometry::Sphere { radius } => {
                    CollisionGeometry::Sphere { radius: *radius }
                }
                urdf_rs::Geometry::Cylinder { radius, length } => CollisionGeometry::Cylinder {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Capsule { radius, length } => CollisionGeometry::Capsule {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Mesh { filename, .. } => CollisionGeometry::Mesh {
                    filename: filename.clone(),
                },
            };
            CollisionShape {
                link: index,
                origin,
                geometry,
            }
        })
        .collect()
}
