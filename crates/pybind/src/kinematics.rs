//! `selfmotion.Kinematics`: the robot model and its kinematics at a joint configuration.

use std::path::PathBuf;

use pyo3::prelude::*;
use selfmotion_kinematics::{
    Chain, DEFAULT_BASE, DEFAULT_TIP, JointGroups, KinematicsState, MAX_GROUPS,
};

use crate::conv::{array1, array2, matrix, pose, vector};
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

    fn at(&mut self, q: &Bound<'_, PyAny>) -> PyResult<&KinematicsState> {
        let q = vector(q, "q", self.chain.dof())?;
        self.state
            .update(&self.chain, &q)
            .map_err(|e| errors::kinematics("q", e))?;
        Ok(&self.state)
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
        let s = self.at(q)?;
        pose(py, s.flange())
    }

    fn link_poses<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Vec<Bound<'py, PyAny>>> {
        let s = self.at(q)?;
        s.frames().as_slice().iter().map(|f| pose(py, f)).collect()
    }

    fn jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.at(q)?;
        matrix(py, &s.jacobian().matrix())
    }

    fn position_jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.at(q)?;
        matrix(py, &s.position_jacobian().matrix())
    }

    fn singular_values<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let s = self.at(q)?;
        Ok(array1(py, s.svd().singular_values().as_slice()))
    }

    fn nullspace<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.at(q)?;
        matrix(py, &s.nullspace().basis())
    }

    fn group_vectors<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = self.chain.dof();
        let s = self.at(q)?;
        let g = s.group_vectors();
        let cols = g.len();
        let mut data = vec![0.0; n * cols];
        for (c, v) in g.iter().enumerate() {
            for r in 0..n {
                data[r * cols + c] = v.vector[r];
            }
        }
        array2(py, n, cols, data)
    }

    fn group_residuals<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let s = self.at(q)?;
        let r: Vec<f64> = s.group_vectors().iter().map(|v| v.residual).collect();
        Ok(array1(py, &r))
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
