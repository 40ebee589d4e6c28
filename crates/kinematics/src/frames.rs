//! Forward kinematics: the pose of every link frame and of the flange.

use nalgebra::IsometryMatrix3;

use crate::error::KinematicsError;
use crate::model::Chain;

/// Pose of every link on a chain in the base frame, base to tip, filled by
/// [`Chain::link_frames`]. Allocate it once with [`LinkFrames::new`] and reuse it: filling it
/// never allocates.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkFrames {
    frames: Vec<IsometryMatrix3<f64>>,
}

impl LinkFrames {
    /// A buffer sized for `chain`, holding identity poses.
    pub fn new(chain: &Chain) -> Self {
        LinkFrames {
            frames: vec![IsometryMatrix3::identity(); chain.segment_count()],
        }
    }

    /// Poses in the order of [`Chain::link_names`].
    pub fn as_slice(&self) -> &[IsometryMatrix3<f64>] {
        &self.frames
    }

    /// Pose of the tip (flange) link.
    pub fn flange(&self) -> &IsometryMatrix3<f64> {
        self.frames
            .last()
            .expect("a chain has at least one segment")
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Always false: a chain has at least one link.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

impl Chain {
    /// Checks that `q` has one finite value per movable joint.
    pub fn check_joints(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() != self.dof() {
            return Err(KinematicsError::DofMismatch {
                expected: self.dof(),
                got: q.len(),
            });
        }
        match q.iter().position(|v| !v.is_finite()) {
            Some(index) => Err(KinematicsError::NonFinite { index }),
            None => Ok(()),
        }
    }

    /// Walks the chain at `q` (already checked) and hands every segment's link pose to `visit`.
    #[inline]
    pub(crate) fn walk(&self, q: &[f64], mut visit: impl FnMut(usize, &IsometryMatrix3<f64>)) {
        let mut pose = IsometryMatrix3::<f64>::identity();
        for (i, seg) in self.segments().iter().enumerate() {
            pose.translation.vector += pose.rotation * seg.origin.translation.vector;
            if !seg.origin_is_translation {
                pose.rotation *= seg.origin.rotation;
            }
            if let Some(axis) = &seg.axis {
                axis.rotate(&mut pose.rotation, q[seg.joint_index]);
            }
            visit(i, &pose);
        }
    }

    /// Fills `frames` with the pose of every link of the chain at joint positions `q`.
    ///
    /// ```
    /// use selfmotion_kinematics::{Chain, LinkFrames};
    /// let chain = Chain::iiwa7();
    /// let mut frames = LinkFrames::new(&chain);
    /// chain.link_frames(&[0.0; 7], &mut frames).unwrap();
    /// assert!((frames.flange().translation.z - 1.266).abs() < 1e-12);
    /// ```
    pub fn link_frames(&self, q: &[f64], frames: &mut LinkFrames) -> Result<(), KinematicsError> {
        self.check_joints(q)?;
        if frames.frames.len() != self.segment_count() {
            return Err(KinematicsError::DofMismatch {
                expected: self.segment_count(),
                got: frames.frames.len(),
            });
        }
        self.walk(q, |i, pose| frames.frames[i] = *pose);
        Ok(())
    }

    /// Pose of the tip (flange) link in the base frame at joint positions `q`.
    ///
    /// ```
    /// use selfmotion_kinematics::Chain;
    /// let flange = Chain::iiwa7().flange_pose(&[0.0; 7]).unwrap();
    /// assert!((flange.translation.vector - nalgebra::Vector3::new(0.0, 0.0, 1.266)).norm() < 1e-12);
    /// ```
    pub fn flange_pose(&self, q: &[f64]) -> Result<IsometryMatrix3<f64>, KinematicsError> {
        self.check_joints(q)?;
        let mut last = IsometryMatrix3::identity();
        self.walk(q, |_, pose| last = *pose);
        Ok(last)
    }
}
