//! `selfmotion.Kinematics`: the robot model and its kinematics at a joint configuration.

use std::path::PathBuf;

use pyo3::prelude::*;
use selfmotion_kinematics::{Chain, JointGroups, KinematicsState, MAX_GROUPS};

use crate::conv::{array_nd, array1, configurations};
use crate::errors;

/// The thesis' four iiwa groups for a 7-joint arm, else one group per joint.
pub fn default_groups(dof: usize) -> Vec<Vec<usize>> {
    if dof == 7 {
        vec![vec![0, 1, 2], vec![1, 3, 5], vec![0, 3, 4], vec![6]]
    } else {
        (0..dof.min(MAX_GROUPS)).map(|i| vec![i]).collect()
    }
}

/// A kinematic chain: forward kinematics, Jacobians, singular values, null space and the
/// joint-group vectors. The group vectors keep a continuous sign from one call to the next
/// (:meth:`reset` forgets it).
///
/// Built by :meth:`iiwa7`, :meth:`from_urdf` or :meth:`from_urdf_string`.
#[pyclass(name = "Kinematics", module = "selfmotion._native")]
pub struct PyKinematics {
    chain: Chain,
    groups: Vec<Vec<usize>>,
    state: KinematicsState,
}

impl PyKinematics {
    fn new(chain: Chain, groups: Option<Vec<Vec<usize>>>) -> PyResult<Self> {
        let groups = groups.unwrap_or_else(|| default_groups(chain.dof()));
        let lists: Vec<&[usize]> = groups.iter().map(Vec::as_slice).collect();
        let joint_groups = JointGroups::new(chain.dof(), &lists).map_err(errors::group)?;
        let state = KinematicsState::new(&chain, joint_groups);
        Ok(PyKinematics {
            chain,
            groups,
            state,
        })
    }

    /// `per` at every configuration of `q` — `(n,)`: its result of shape `shape`; `(m, n)`: the
    /// `m` results stacked, shape `(m, *shape)`, computed in order (the group vectors' signs
    /// follow the batch as they follow successive calls).
    fn each<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        shape: &[usize],
        per: impl Fn(&KinematicsState, &mut Vec<f64>),
    ) -> PyResult<Bound<'py, PyAny>> {
        let (qs, batched) = configurations(q, "q", self.chain.dof())?;
        let mut data = Vec::with_capacity(qs.len() * shape.iter().product::<usize>());
        for q in &qs {
            self.state
                .update(&self.chain, q)
                .map_err(|e| errors::kinematics("q", e))?;
            per(&self.state, &mut data);
        }
        let mut full = Vec::with_capacity(shape.len() + 1);
        if batched {
            full.push(qs.len());
        }
        full.extend_from_slice(shape);
        array_nd(py, &full, data)
    }

    /// The model.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }
}

#[pymethods]
impl PyKinematics {
    /// The embedded KUKA LBR iiwa 7 (``link_0`` → ``link_ee``), with the thesis' four joint
    /// groups unless ``groups`` (lists of 0-based joint indices) says otherwise.
    ///
    /// Raises:
    ///     selfmotion.errors.ConfigError: invalid ``groups``.
    #[staticmethod]
    #[pyo3(signature = (groups=None))]
    fn iiwa7(groups: Option<Vec<Vec<usize>>>) -> PyResult<Self> {
        Self::new(Chain::iiwa7(), groups)
    }

    /// A chain from a URDF file, between the links ``base`` and ``tip`` (default groups: the
    /// thesis' for 7 joints, else one per joint).
    ///
    /// Raises:
    ///     selfmotion.errors.ModelError: the file, links or joints cannot be used.
    ///     selfmotion.errors.ConfigError: invalid ``groups``.
    #[staticmethod]
    #[pyo3(signature = (path, base="link_0", tip="link_ee", groups=None))]
    fn from_urdf(
        path: PathBuf,
        base: &str,
        tip: &str,
        groups: Option<Vec<Vec<usize>>>,
    ) -> PyResult<Self> {
        let chain = Chain::from_urdf_file(&path, base, tip).map_err(errors::model)?;
        Self::new(chain, groups)
    }

    /// As :meth:`from_urdf`, from URDF text.
    #[staticmethod]
    #[pyo3(signature = (urdf, base="link_0", tip="link_ee", groups=None))]
    fn from_urdf_string(
        urdf: &str,
        base: &str,
        tip: &str,
        groups: Option<Vec<Vec<usize>>>,
    ) -> PyResult<Self> {
        let chain = Chain::from_urdf_str(urdf, base, tip).map_err(errors::model)?;
        Self::new(chain, groups)
    }

    /// Number of movable joints n.
    #[getter]
    fn dof(&self) -> usize {
        self.chain.dof()
    }

    /// The URDF robot name.
    #[getter]
    fn name(&self) -> &str {
        self.chain.robot_name()
    }

    /// The base link: every pose is in its frame.
    #[getter]
    fn base_link(&self) -> &str {
        self.chain.base_link()
    }

    /// The tip link (the flange).
    #[getter]
    fn tip_link(&self) -> &str {
        self.chain.tip_link()
    }

    /// The movable joints' URDF names, base to tip.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.chain.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// (n,) lower position limits, rad.
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.chain.lower())
    }

    /// (n,) upper position limits, rad.
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.chain.upper())
    }

    /// (n,) velocity limits, rad/s.
    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.chain.velocity_limits())
    }

    /// (n,) effort limits, N·m (0 where the URDF gives none).
    #[getter]
    fn effort_limits<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.chain.effort_limits())
    }

    /// The joint groups, 0-based joint indices.
    #[getter]
    fn groups(&self) -> Vec<Vec<usize>> {
        self.groups.clone()
    }

    /// Number of joint groups.
    #[getter]
    fn n_groups(&self) -> usize {
        self.groups.len()
    }

    /// The URDF text the chain was built from.
    #[getter]
    fn urdf(&self) -> &str {
        self.chain.urdf()
    }

    /// (4, 4) homogeneous flange pose in the base frame.
    ///
    /// Like every method taking ``q``: ``q`` is one configuration, shape ``(n,)``, or a batch,
    /// shape ``(m, n)``, of any real dtype (converted to float64; booleans and complex numbers
    /// raise TypeError, a wrong shape or a non-finite value ValueError). A batch gives the
    /// results stacked along a first axis of length ``m`` (here ``(m, 4, 4)``), computed in
    /// order.
    fn fk<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        self.each(py, q, &[4, 4], |s, out| push_pose(out, s.flange()))
    }

    /// (4, 4) pose of every link of the chain after the base, base frame (a batch: one
    /// ``(m, 4, 4)`` array per link).
    fn link_poses<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Vec<Bound<'py, PyAny>>> {
        let links = self.chain.link_names().len();
        let (qs, batched) = configurations(q, "q", self.chain.dof())?;
        let mut per_link = vec![Vec::with_capacity(qs.len() * 16); links];
        for q in &qs {
            self.state
                .update(&self.chain, q)
                .map_err(|e| errors::kinematics("q", e))?;
            for (out, frame) in per_link.iter_mut().zip(self.state.frames().as_slice()) {
                push_pose(out, frame);
            }
        }
        let shape: &[usize] = if batched { &[qs.len(), 4, 4] } else { &[4, 4] };
        per_link
            .into_iter()
            .map(|data| array_nd(py, shape, data))
            .collect()
    }

    /// (6, n) geometric Jacobian at the flange, base frame, linear rows first (a batch:
    /// ``(m, 6, n)``).
    fn jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = self.chain.dof();
        self.each(py, q, &[6, n], |s, out| {
            push_matrix(out, &s.jacobian().matrix())
        })
    }

    /// (3, n) the linear rows of :meth:`jacobian` (a batch: ``(m, 3, n)``).
    fn position_jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = self.chain.dof();
        self.each(py, q, &[3, n], |s, out| {
            push_matrix(out, &s.position_jacobian().matrix())
        })
    }

    /// (6,) singular values of the Jacobian, descending (a batch: ``(m, 6)``).
    fn singular_values<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let k = self.state.svd().singular_values().len();
        self.each(py, q, &[k], |s, out| {
            out.extend_from_slice(s.svd().singular_values().as_slice())
        })
    }

    /// (n, n−3) orthonormal basis of null(J_p) (at a position singularity, n−3 directions of
    /// the larger null space; a batch: ``(m, n, n−3)``).
    fn nullspace<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (rows, cols) = self.state.nullspace().basis().shape();
        self.each(py, q, &[rows, cols], |s, out| {
            push_matrix(out, &s.nullspace().basis())
        })
    }

    /// (n, n_groups) unit null-space directions that move each group (a zero column where a
    /// group cannot move with the flange position held). Their signs stay continuous from one
    /// configuration to the next — along a batch as over successive calls (:meth:`reset`).
    fn group_vectors<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = self.chain.dof();
        let cols = self.groups.len();
        self.each(py, q, &[n, cols], |s, out| {
            let g = s.group_vectors();
            for r in 0..n {
                out.extend(g.iter().map(|v| v.vector[r]));
            }
        })
    }

    /// (n_groups,) how much joints outside each group move with its vector, 0..1 (a batch:
    /// ``(m, n_groups)``).
    fn group_residuals<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let cols = self.groups.len();
        self.each(py, q, &[cols], |s, out| {
            out.extend(s.group_vectors().iter().map(|v| v.residual))
        })
    }

    /// Forgets the group vectors' signs (the next call uses the initial sign rule).
    fn reset(&mut self) {
        self.state.reset_group_signs();
    }

    fn __repr__(&self) -> String {
        format!(
            "Kinematics(name={:?}, dof={}, base={:?}, tip={:?})",
            self.chain.robot_name(),
            self.chain.dof(),
            self.chain.base_link(),
            self.chain.tip_link()
        )
    }
}

/// Appends a 4×4 homogeneous transform, row-major.
fn push_pose(out: &mut Vec<f64>, iso: &nalgebra::IsometryMatrix3<f64>) {
    push_matrix(out, &iso.to_homogeneous());
}

/// Appends a matrix, row-major.
fn push_matrix<R, C, S>(out: &mut Vec<f64>, m: &nalgebra::Matrix<f64, R, C, S>)
where
    R: nalgebra::Dim,
    C: nalgebra::Dim,
    S: nalgebra::RawStorage<f64, R, C>,
{
    let (rows, cols) = m.shape();
    for r in 0..rows {
        for c in 0..cols {
            out.push(m[(r, c)]);
        }
    }
}
