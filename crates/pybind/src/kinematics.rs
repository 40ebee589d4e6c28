//! `selfmotion.Kinematics`: the robot model and its kinematics at a joint configuration.

use std::path::PathBuf;

use pyo3::prelude::*;
use selfmotion_kinematics::{
    Chain, DEFAULT_BASE, DEFAULT_TIP, JointGroups, KinematicsState, MAX_GROUPS,
};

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

/// A kinematic chain (see the stubs for the documented interface).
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
    /// The embedded KUKA LBR iiwa 7 model.
    #[staticmethod]
    #[pyo3(signature = (groups=None))]
    fn iiwa7(groups: Option<Vec<Vec<usize>>>) -> PyResult<Self> {
        Self::new(Chain::iiwa7(), groups)
    }

    /// A chain from a URDF file, between links `base` and `tip`.
    #[staticmethod]
    #[pyo3(signature = (path, base=DEFAULT_BASE.to_owned(), tip=DEFAULT_TIP.to_owned(), groups=None))]
    fn from_urdf(
        path: PathBuf,
        base: String,
        tip: String,
        groups: Option<Vec<Vec<usize>>>,
    ) -> PyResult<Self> {
        let chain = Chain::from_urdf_file(&path, &base, &tip).map_err(errors::model)?;
        Self::new(chain, groups)
    }

    /// A chain from URDF text.
    #[staticmethod]
    #[pyo3(signature = (urdf, base=DEFAULT_BASE.to_owned(), tip=DEFAULT_TIP.to_owned(), groups=None))]
    fn from_urdf_string(
        urdf: &str,
        base: String,
        tip: String,
        groups: Option<Vec<Vec<usize>>>,
    ) -> PyResult<Self> {
        let chain = Chain::from_urdf_str(urdf, &base, &tip).map_err(errors::model)?;
        Self::new(chain, groups)
    }

    #[getter]
    fn dof(&self) -> usize {
        self.chain.dof()
    }

    #[getter]
    fn name(&self) -> &str {
        self.chain.robot_name()
    }

    #[getter]
    fn base_link(&self) -> &str {
        self.chain.base_link()
    }

    #[getter]
    fn tip_link(&self) -> &str {
        self.chain.tip_link()
    }

    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.chain.joints().iter().map(|j| j.name.clone()).collect()
    }

    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.chain.lower())
    }

    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.chain.upper())
    }

    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.chain.velocity_limits())
    }

    #[getter]
    fn effort_limits<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.chain.effort_limits())
    }

    #[getter]
    fn groups(&self) -> Vec<Vec<usize>> {
        self.groups.clone()
    }

    #[getter]
    fn n_groups(&self) -> usize {
        self.groups.len()
    }

    #[getter]
    fn urdf(&self) -> &str {
        self.chain.urdf()
    }

    fn fk<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        self.each(py, q, &[4, 4], |s, out| push_pose(out, s.flange()))
    }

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
