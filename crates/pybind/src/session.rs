//! `selfmotion.Hand`, `State`, `Feedback` and the offline `Session`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use pyo3::prelude::*;
use selfmotion_server::Hand;
use selfmotion_server::apps::session::{Session, SessionBuilder};
use selfmotion_server::config::{BackendKind, ServerConfig};
use selfmotion_server::wire::{FeedbackMsg, State};

use crate::conv::{array1, floats, pose};
use crate::errors::{self, type_error, value_error};

/// One hand controller's pose and buttons (world frame, metres, quaternion `[x, y, z, w]`).
#[pyclass(name = "Hand", module = "selfmotion._native", frozen)]
#[derive(Clone)]
pub struct PyHand {
    /// The hand.
    pub inner: Hand,
}

#[pymethods]
impl PyHand {
    #[new]
    #[pyo3(signature = (position=None, orientation=None, trigger=0.0, grip=0.0, buttons=0, tracked=true))]
    fn new(
        position: Option<&Bound<'_, PyAny>>,
        orientation: Option<&Bound<'_, PyAny>>,
        trigger: f64,
        grip: f64,
        buttons: u32,
        tracked: bool,
    ) -> PyResult<Self> {
        let mut inner = Hand::at([0.0; 3], [0.0, 0.0, 0.0, 1.0], trigger);
        if let Some(p) = position {
            let (v, _) = floats(p, "position", &[Some(3)])?;
            inner.position = [v[0], v[1], v[2]];
        }
        if let Some(o) = orientation {
            let (v, _) = floats(o, "orientation", &[Some(4)])?;
            inner.orientation = [v[0], v[1], v[2], v[3]];
        }
        inner.grip = grip;
        inner.buttons = buttons;
        inner.tracked = tracked;
        Ok(PyHand { inner })
    }

    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.position)
    }

    #[getter]
    fn orientation<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.orientation)
    }

    #[getter]
    fn trigger(&self) -> f64 {
        self.inner.trigger
    }

    #[getter]
    fn grip(&self) -> f64 {
        self.inner.grip
    }

    #[getter]
    fn buttons(&self) -> u32 {
        self.inner.buttons
    }

    #[getter]
    fn tracked(&self) -> bool {
        self.inner.tracked
    }

    fn __repr__(&self) -> String {
        let h = &self.inner;
        format!(
            "Hand(position={:?}, orientation={:?}, trigger={}, tracked={})",
            h.position, h.orientation, h.trigger, h.tracked
        )
    }
}

/// A hand argument: `None` (untracked) or a `Hand`.
pub fn hand(obj: Option<&Bound<'_, PyAny>>, arg: &str) -> PyResult<Option<Hand>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => o
            .cast::<PyHand>()
            .map(|h| Some(h.get().inner))
            .map_err(|_| type_error(arg, "expected a selfmotion.Hand or None")),
    }
}

/// A group argument: `None` or a non-negative int.
pub fn group(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => {
            if o.is_instance_of::<pyo3::types::PyBool>() {
                return Err(type_error("group", "expected an int or None, got bool"));
            }
            let g: i64 = o
                .extract()
                .map_err(|_| type_error("group", "expected an int or None"))?;
            usize::try_from(g)
                .map(Some)
                .map_err(|_| value_error("group", format!("must be ≥ 0, got {g}")))
        }
    }
}

/// The state after one control period.
#[pyclass(name = "State", module = "selfmotion._native", frozen)]
pub struct PyState {
    /// The decoded state.
    pub inner: State,
}

#[pymethods]
impl PyState {
    #[getter]
    fn t(&self) -> f64 {
        self.inner.t
    }

    #[getter]
    fn cycle(&self) -> u64 {
        self.inner.cycle
    }

    #[getter]
    fn input_seq(&self) -> u64 {
        self.inner.input_seq
    }

    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.q)
    }

    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.qd)
    }

    #[getter]
    fn q_cmd<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.q_cmd)
    }

    #[getter]
    fn flange<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pose(py, &self.inner.flange)
    }

    #[getter]
    fn flange_cmd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pose(py, &self.inner.flange_cmd)
    }

    #[getter]
    fn mode(&self) -> &'static str {
        self.inner.mode.as_str()
    }

    #[getter]
    fn status(&self) -> &'static str {
        self.inner.status.code.as_str()
    }

    #[getter]
    fn status_joint(&self) -> Option<u8> {
        self.inner.status.joint
    }

    #[getter]
    fn joint_status(&self) -> Vec<&'static str> {
        self.inner.joint_status.iter().map(|s| s.as_str()).collect()
    }

    #[getter]
    fn sigma_min(&self) -> f64 {
        self.inner.sigma_min
    }

    #[getter]
    fn collision(&self) -> bool {
        self.inner.collision
    }

    #[getter]
    fn clearance(&self) -> &'static str {
        self.inner.clearance.as_str()
    }

    #[getter]
    fn closest(&self) -> Option<(String, String, f64)> {
        self.inner
            .closest
            .map(|(a, b, d)| (a.to_string(), b.to_string(), d))
    }

    #[getter]
    fn status_pair(&self) -> Option<(String, String)> {
        self.inner
            .status
            .pair
            .map(|(a, b)| (a.to_string(), b.to_string()))
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "State(t={:.3}, mode={:?}, status={:?}, flange=[{:.4}, {:.4}, {:.4}])",
            s.t,
            s.mode.as_str(),
            s.status.code.as_str(),
            s.flange.translation.x,
            s.flange.translation.y,
            s.flange.translation.z
        )
    }
}

/// Operator feedback of one control period.
#[pyclass(name = "Feedback", module = "selfmotion._native", frozen)]
pub struct PyFeedback {
    /// The decoded feedback.
    pub inner: FeedbackMsg,
}

#[pymethods]
impl PyFeedback {
    #[getter]
    fn t(&self) -> f64 {
        self.inner.t
    }

    #[getter]
    fn normalized<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.inner.normalized())
    }

    #[getter]
    fn joint_status(&self) -> Vec<&'static str> {
        self.inner.joint_statuses().map(|s| s.as_str()).collect()
    }

    #[getter]
    fn colors(&self) -> Vec<&'static str> {
        self.inner.colors().map(|c| c.as_str()).collect()
    }

    #[getter]
    fn hints(&self) -> Vec<i8> {
        self.inner.group_hints().to_vec()
    }

    #[getter]
    fn singular(&self) -> bool {
        self.inner.is_singular()
    }

    #[getter]
    fn haptic(&self) -> Option<(&'static str, f64, f64)> {
        self.inner
            .haptic_pulse()
            .map(|p| (p.hand.as_str(), p.amplitude, p.duration))
    }

    #[getter]
    fn group_residuals<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.inner.residuals())
    }

    fn __repr__(&self) -> String {
        format!(
            "Feedback(t={:.3}, colors={:?}, haptic={:?})",
            self.inner.t,
            self.inner.colors().map(|c| c.as_str()).collect::<Vec<_>>(),
            self.haptic()
        )
    }
}

/// The control core and a simulated arm stepped in-process.
#[pyclass(name = "Session", module = "selfmotion._native", unsendable)]
pub struct PySession {
    inner: Session,
}

fn backend_kind(name: &str) -> PyResult<BackendKind> {
    match name {
        "kinematic" => Ok(BackendKind::Kinematic),
        "rapier" => Ok(BackendKind::Rapier),
        other => Err(value_error(
            "backend",
            format!("expected \"kinematic\" or \"rapier\", got {other:?}"),
        )),
    }
}

/// A server configuration from a TOML file path (or the defaults).
pub fn load_config(config: Option<PathBuf>, config_toml: Option<&str>) -> PyResult<ServerConfig> {
    match (config, config_toml) {
        (Some(_), Some(_)) => Err(value_error(
            "config_toml",
            "give `config` or `config_toml`, not both",
        )),
        (Some(path), None) => ServerConfig::from_file(&path).map_err(errors::config),
        (None, Some(text)) => ServerConfig::from_toml(text).map_err(errors::config),
        (None, None) => Ok(ServerConfig::default()),
    }
}

#[pymethods]
impl PySession {
    #[new]
    #[pyo3(signature = (backend="kinematic", q0=None, config=None, *, config_toml=None, record=None, record_every=1, metadata=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        backend: &str,
        q0: Option<&Bound<'_, PyAny>>,
        config: Option<PathBuf>,
        config_toml: Option<&str>,
        record: Option<PathBuf>,
        record_every: u64,
        metadata: Option<BTreeMap<String, String>>,
    ) -> PyResult<Self> {
        let mut cfg = load_config(config, config_toml)?;
        cfg.backend = backend_kind(backend)?;
        let mut builder = SessionBuilder::new(cfg);
        if let Some(q0) = q0.filter(|o| !o.is_none()) {
            let (q, _) = floats(q0, "q0", &[None])?;
            builder = builder.q0(q);
        }
        if let Some(path) = record {
            builder = builder.record(path);
        }
        builder = builder.record_every(record_every);
        for (k, v) in metadata.unwrap_or_default() {
            builder = builder.metadata(k, v);
        }
        Ok(PySession {
            inner: builder.build().map_err(errors::session)?,
        })
    }

    #[pyo3(signature = (right=None, left=None, group=None, periods=1))]
    fn step(
        &mut self,
        right: Option<&Bound<'_, PyAny>>,
        left: Option<&Bound<'_, PyAny>>,
        group: Option<&Bound<'_, PyAny>>,
        periods: usize,
    ) -> PyResult<PyState> {
        let right = hand(right, "right")?;
        let left = hand(left, "left")?;
        let group = self::group(group)?;
        let inner = self
            .inner
            .step(right, left, group, periods)
            .map_err(errors::session)?;
        Ok(PyState { inner })
    }

    fn feedback(&self) -> Option<PyFeedback> {
        self.inner.feedback().map(|inner| PyFeedback { inner })
    }

    fn finish(&mut self) -> PyResult<Option<BTreeMap<String, String>>> {
        let summary = self.inner.finish().map_err(errors::session)?;
        Ok(summary.map(|s| {
            BTreeMap::from([
                ("path".to_owned(), s.path.display().to_string()),
                ("input".to_owned(), s.input.to_string()),
                ("state".to_owned(), s.state.to_string()),
                ("feedback".to_owned(), s.feedback.to_string()),
                ("tf".to_owned(), s.tf.to_string()),
                ("dropped".to_owned(), s.dropped.to_string()),
            ])
        }))
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&mut self, _args: &Bound<'_, pyo3::types::PyTuple>) -> PyResult<bool> {
        self.finish()?;
        Ok(false)
    }

    #[getter]
    fn dof(&self) -> usize {
        self.inner.chain().dof()
    }

    #[getter]
    fn period(&self) -> f64 {
        self.inner.period()
    }

    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner
            .chain()
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "Session(dof={}, period={}, t={:.3})",
            self.inner.chain().dof(),
            self.inner.period(),
            self.inner.time()
        )
    }
}
