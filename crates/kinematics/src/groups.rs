//! Joint groups and their self-motion vectors (thesis eq. 11–12).
//!
//! A group is a set of joints the operator wants to move while the flange position stays put.
//! Its vector is the unit `v ∈ null(J_p)` that moves the joints *outside* the group the least:
//! minimise `‖P_out·v‖` over unit `v` in the null space. With the null-space projector
//! `P = N·Nᵀ` this is the top eigenvector `u` of the in-group block `P[G, G]` (eigenvalue `μ`),
//! lifted back as `v = P[:, G]·u / √μ`; the residual `‖P_out·v‖ = √(1 − μ)` says how pure the
//! motion is (0: only group joints move). Group {A1, A2, A3} of the iiwa is pure (the shoulder is
//! spherical), {A7} is exactly ±e₇, {A2, A4, A6} and {A1, A4, A5} are pure only in special poses.
//!
//! **Sign convention.** A vector's sign is arbitrary; to keep it stable along a motion,
//! [`GroupVectors::update`] flips each new vector so that `v · v_previous ≥ 0`. Without a
//! previous vector (the first update, after [`GroupVectors::reset`], or after the group could
//! not move) the in-group component of largest magnitude is made positive.

use crate::eigen::{sym3_eigenvalues, sym3_eigenvector, symmetric_eigen};
use crate::error::GroupError;
use crate::jacobian::JointVector;
use crate::model::MAX_DOF;
use crate::nullspace::NullSpace;
use nalgebra::SMatrix;

/// The most groups a [`JointGroups`] may hold.
pub const MAX_GROUPS: usize = 8;

/// Below this in-group share `μ` of a null-space motion a group is reported as unable to move.
pub const MIN_GROUP_SHARE: f64 = 1e-10;

/// One joint group: a set of 0-based joint indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct JointGroup {
    joints: [u8; MAX_DOF],
    len: u8,
}

impl JointGroup {
    /// The joint indices, ascending.
    pub fn joints(&self) -> impl ExactSizeIterator<Item = usize> + '_ {
        self.joints[..self.len as usize].iter().map(|&j| j as usize)
    }

    /// Whether joint `index` is in the group.
    pub fn contains(&self, index: usize) -> bool {
        self.joints().any(|j| j == index)
    }

    /// Number of joints in the group.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the group is empty (never, for a group of a valid [`JointGroups`]).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// A validated set of joint groups for a chain with `dof` joints.
///
/// ```
/// use selfmotion_kinematics::JointGroups;
/// let g = JointGroups::iiwa_thesis();
/// assert_eq!(g.len(), 4);
/// assert_eq!(g.get(1).unwrap().joints().collect::<Vec<_>>(), vec![1, 3, 5]); // A2, A4, A6
/// assert!(JointGroups::new(7, &[&[0, 9]]).is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JointGroups {
    groups: [JointGroup; MAX_GROUPS],
    count: usize,
    dof: usize,
}

impl JointGroups {
    /// Groups from lists of 0-based joint indices.
    pub fn new(dof: usize, groups: &[&[usize]]) -> Result<Self, GroupError> {
        if dof <= 3 {
            return Err(GroupError::NoNullSpace { dof });
        }
        if groups.len() > MAX_GROUPS {
            return Err(GroupError::TooMany {
                count: groups.len(),
                max: MAX_GROUPS,
            });
        }
        let mut out = JointGroups {
            groups: [JointGroup::default(); MAX_GROUPS],
            count: groups.len(),
            dof,
        };
        for (g, joints) in groups.iter().enumerate() {
            if joints.is_empty() {
                return Err(GroupError::Empty { group: g });
            }
            let mut sorted = [0u8; MAX_DOF];
            for (k, &index) in joints.iter().enumerate() {
                if index >= dof {
                    return Err(GroupError::JointOutOfRange {
                        group: g,
                        index,
                        dof,
                    });
                }
                if joints[..k].contains(&index) {
                    return Err(GroupError::Duplicate { group: g, index });
                }
                sorted[k] = index as u8;
            }
            sorted[..joints.len()].sort_unstable();
            out.groups[g] = JointGroup {
                joints: sorted,
                len: joints.len() as u8,
            };
        }
        Ok(out)
    }

    /// The thesis' four iiwa groups: {A1, A2, A3}, {A2, A4, A6}, {A1, A4, A5}, {A7}.
    pub fn iiwa_thesis() -> Self {
        Self::new(7, &[&[0, 1, 2], &[1, 3, 5], &[0, 3, 4], &[6]]).expect("valid groups")
    }

    /// Number of groups.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether there are no groups.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The chain size the groups were validated for.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Group `i`, if it exists.
    pub fn get(&self, i: usize) -> Option<&JointGroup> {
        self.groups[..self.count].get(i)
    }

    /// All groups in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &JointGroup> {
        self.groups[..self.count].iter()
    }
}

/// The self-motion vector of one group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupVector {
    /// Unit joint-space direction in `null(J_p)` (zero when the group cannot move).
    pub vector: JointVector,
    /// `‖P_out·v‖ ∈ [0, 1]`: how much joints outside the group move per unit motion
    /// (1 when the group cannot move).
    pub residual: f64,
    /// Whether a null-space motion that involves the group exists here.
    pub available: bool,
}

impl GroupVector {
    const NONE: GroupVector = GroupVector {
        vector: JointVector::from_array_storage(nalgebra::ArrayStorage([[0.0; MAX_DOF]])),
        residual: 1.0,
        available: false,
    };
}

/// Largest eigenvalue and its unit eigenvector of the block `p[index, index]`, in a storage size
/// that fits the group (the thesis' groups have one to three joints).
fn top_eigenvector(p: &SMatrix<f64, MAX_DOF, MAX_DOF>, index: &[usize]) -> (f64, [f64; MAX_DOF]) {
    fn solve<const M: usize>(
        p: &SMatrix<f64, MAX_DOF, MAX_DOF>,
        index: &[usize],
    ) -> (f64, [f64; MAX_DOF]) {
        let mut block = SMatrix::<f64, M, M>::zeros();
        for (a, &ja) in index.iter().enumerate() {
            for (b, &jb) in index.iter().enumerate() {
                block[(a, b)] = p[(ja, jb)];
            }
        }
        let (mu, u) = symmetric_eigen(&block, index.len());
        let mut out = [0.0; MAX_DOF];
        for (a, o) in out.iter_mut().enumerate().take(index.len()) {
            *o = u[(a, 0)];
        }
        (mu[0], out)
    }
    match index.len() {
        1 => {
            let mut out = [0.0; MAX_DOF];
            out[0] = 1.0;
            (p[(index[0], index[0])], out)
        }
        2 | 3 => {
            // Closed form when the top eigenvalue is simple (the usual case), Jacobi otherwise.
            let mut block = nalgebra::Matrix3::zeros();
            for (a, &ja) in index.iter().enumerate() {
                for (b, &jb) in index.iter().enumerate() {
                    block[(a, b)] = p[(ja, jb)];
                }
            }
            let mu = sym3_eigenvalues(&block)[0];
            match sym3_eigenvector(&block, mu) {
                Some(u) => {
                    let mut out = [0.0; MAX_DOF];
                    out[..3].copy_from_slice(u.as_slice());
                    (mu, out)
                }
                None => solve::<3>(p, index),
            }
        }
        _ => solve::<MAX_DOF>(p, index),
    }
}

/// The vectors of every group of a [`JointGroups`], tracked along a motion for a stable sign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupVectors {
    vectors: [GroupVector; MAX_GROUPS],
    count: usize,
}

impl GroupVectors {
    /// Vectors for `groups`, none computed yet.
    pub fn new(groups: &JointGroups) -> Self {
        GroupVectors {
            vectors: [GroupVector::NONE; MAX_GROUPS],
            count: groups.len(),
        }
    }

    /// Forgets the previous vectors, so the next update uses the initial sign rule.
    pub fn reset(&mut self) {
        self.vectors = [GroupVector::NONE; MAX_GROUPS];
    }

    /// Recomputes every group's vector from `null`, keeping signs continuous with the last update.
    pub fn update(&mut self, null: &NullSpace, groups: &JointGroups) {
        self.count = groups.len();
        let n = null.dof();
        let p = null.projector();
        for (g, group) in groups.iter().enumerate() {
            let previous = self.vectors[g];
            let mut index = [0usize; MAX_DOF];
            for (a, ja) in group.joints().enumerate() {
                index[a] = ja;
            }
            let size = group.len();
            let (mu, u) = top_eigenvector(p, &index[..size]);
            if mu < MIN_GROUP_SHARE || n <= 3 {
                self.vectors[g] = GroupVector::NONE;
                continue;
            }
            let mut v = JointVector::zeros();
            for a in 0..size {
                let w = u[a];
                for r in 0..n {
                    v[r] += p[(r, index[a])] * w;
                }
            }
            let norm = v.norm();
            v /= norm;
            let flip = if previous.available {
                v.dot(&previous.vector) < 0.0
            } else {
                let mut largest = 0.0f64;
                for &j in &index[..size] {
                    if v[j].abs() > largest.abs() {
                        largest = v[j];
                    }
                }
                largest < 0.0
            };
            if flip {
                v = -v;
            }
            let mut out2 = 0.0;
            for r in 0..n {
                if !group.contains(r) {
                    out2 += v[r] * v[r];
                }
            }
            self.vectors[g] = GroupVector {
                vector: v,
                residual: out2.sqrt(),
                available: true,
            };
        }
    }

    /// Number of groups.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether there are no groups.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The vector of group `i`.
    pub fn get(&self, i: usize) -> Option<&GroupVector> {
        self.vectors[..self.count].get(i)
    }

    /// All group vectors in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &GroupVector> {
        self.vectors[..self.count].iter()
    }
}
