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

/// One hand controller: pose in the robot's world frame, trigger, grip, buttons. Values are
/// validated by the control core (a refused input holds the arm with a status), shapes here.
///
/// Args:
///     position: (3,) position, m (default the origin).
///     orientation: (4,) quaternion ``[x, y, z, w]`` (default the identity).
///     trigger: analog trigger 0..1; it clutches at 0.6 and lets go at 0.4 (the defaults of
///         ``[teleop.clutch]``).
///     grip: analog grip 0..1.
///     buttons: button bit mask.
///     tracked: whether the pose is tracked; an untracked hand counts as released.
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

    /// (3,) position, m, world frame.
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.position)
    }

    /// (4,) orientation quaternion ``[x, y, z, w]``, world frame.
    #[getter]
    fn orientation<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.orientation)
    }

    /// Analog trigger, 0..1.
    #[getter]
    fn trigger(&self) -> f64 {
        self.inner.trigger
    }

    /// Analog grip, 0..1.
    #[getter]
    fn grip(&self) -> f64 {
        self.inner.grip
    }

    /// Button bit mask.
    #[getter]
    fn buttons(&self) -> u32 {
        self.inner.buttons
    }

    /// Whether the pose is tracked.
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

/// The robot state after a control period (from :meth:`Session.step` or :meth:`Client.state`).
#[pyclass(name = "State", module = "selfmotion._native", frozen)]
pub struct PyState {
    /// The decoded state.
    pub inner: State,
}

#[pymethods]
impl PyState {
    /// Time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.inner.t
    }

    /// Control cycles since the start.
    #[getter]
    fn cycle(&self) -> u64 {
        self.inner.cycle
    }

    /// Sequence number of the last accepted input (0 if none).
    #[getter]
    fn input_seq(&self) -> u64 {
        self.inner.input_seq
    }

    /// (n,) measured joint positions, rad.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.q)
    }

    /// (n,) measured joint velocities, rad/s.
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.qd)
    }

    /// (n,) commanded joint positions, rad (always within the limits).
    #[getter]
    fn q_cmd<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, &self.inner.q_cmd)
    }

    /// (4, 4) flange pose at the measured joints, base frame.
    #[getter]
    fn flange<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pose(py, &self.inner.flange)
    }

    /// (4, 4) flange pose at the commanded joints.
    #[getter]
    fn flange_cmd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pose(py, &self.inner.flange_cmd)
    }

    /// The controller: ``"hold"``, ``"end_effector"`` or ``"null_space"``.
    #[getter]
    fn mode(&self) -> &'static str {
        self.inner.mode.as_str()
    }

    /// ``"ok"`` or why the arm did not follow (``"halt_joint_limit"``, ``"input_timeout"``, …;
    /// see :func:`status_codes`).
    #[getter]
    fn status(&self) -> &'static str {
        self.inner.status.code.as_str()
    }

    /// The joint that stopped the arm, for ``halt_joint_limit``.
    #[getter]
    fn status_joint(&self) -> Option<u8> {
        self.inner.status.joint
    }

    /// Per joint: ``"ok"``, ``"near"`` (a limit), ``"lower_limit"`` or ``"upper_limit"``
    /// (:data:`selfmotion.types.JointStatus`).
    #[getter]
    fn joint_status(&self) -> Vec<&'static str> {
        self.inner.joint_status.iter().map(|s| s.as_str()).collect()
    }

    /// Smallest singular value of the Jacobian at the command.
    #[getter]
    fn sigma_min(&self) -> f64 {
        self.inner.sigma_min
    }

    /// Whether a contact was detected this period.
    #[getter]
    fn collision(&self) -> bool {
        self.inner.collision
    }

    /// The clearance indicator: inside a slow distance, at a stop distance, after a contact.
    #[getter]
    fn clearance(&self) -> &'static str {
        self.inner.clearance.as_str()
    }

    /// The pair with the smallest distance at the command and that distance, m (negative:
    /// penetrating): ``("link 7", "obstacle 0", 0.031)`` — links numbered from the base link (0),
    /// obstacles in ``[[obstacles]]`` order, ``"floor"``.
    #[getter]
    fn closest(&self) -> Option<(String, String, f64)> {
        self.inner
            .closest
            .map(|(a, b, d)| (a.to_string(), b.to_string(), d))
    }

    /// The pair a clearance status (``clearance_near``, ``clearance_stop``, ``contact_escape``,
    /// ``collision``) is about.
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

/// Operator feedback of a control period: the joint bars, hints and haptics.
#[pyclass(name = "Feedback", module = "selfmotion._native", frozen)]
pub struct PyFeedback {
    /// The decoded feedback.
    pub inner: FeedbackMsg,
}

#[pymethods]
impl PyFeedback {
    /// Time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.inner.t
    }

    /// (n,) joint positions between the limits, 0 (lower) … 1 (upper).
    #[getter]
    fn normalized<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.inner.normalized())
    }

    /// Per joint: ``"ok"``, ``"near"``, ``"lower_limit"`` or ``"upper_limit"``.
    #[getter]
    fn joint_status(&self) -> Vec<&'static str> {
        self.inner.joint_statuses().map(|s| s.as_str()).collect()
    }

    /// Per joint bar: ``"green"``, ``"red"`` (at a limit) or ``"magenta"`` (at a singularity)
    /// (:data:`selfmotion.types.BarColor`).
    #[getter]
    fn colors(&self) -> Vec<&'static str> {
        self.inner.colors().map(|c| c.as_str()).collect()
    }

    /// Per group: the twist direction that moves away from a limit (−1, 0, +1).
    #[getter]
    fn hints(&self) -> Vec<i8> {
        self.inner.group_hints().to_vec()
    }

    /// Whether the arm is at a singularity.
    #[getter]
    fn singular(&self) -> bool {
        self.inner.is_singular()
    }

    /// A pulse requested this period: (hand, amplitude 0..1, duration s).
    #[getter]
    fn haptic(&self) -> Option<(&'static str, f64, f64)> {
        self.inner
            .haptic_pulse()
            .map(|p| (p.hand.as_str(), p.amplitude, p.duration))
    }

    /// (n_groups,) the joint groups' residuals at the command (:meth:`Kinematics.group_residuals`).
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

/// The control core and a simulated arm stepped in-process, deterministically.
///
/// Args:
///     backend: ``"kinematic"`` (ideal joints) or ``"rapier"`` (rigid-body simulation).
///     q0: (n,) start joints, rad, within the limits (default: the configuration's start).
///     config: a server configuration TOML file (``selfmotion serve --config``).
///     config_toml: the same as text.
///     record: record to this MCAP file; ``record_every`` keeps every n-th period.
///     metadata: key/value pairs for the recording's ``selfmotion.session`` record.
///
/// Raises:
///     selfmotion.errors.ConfigError: the configuration is invalid.
///     selfmotion.errors.SessionError: the session cannot start (a start outside the limits,
///         a recording that cannot be created).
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

    /// Runs ``periods`` control periods (default one) with this input; ``None`` hands are
    /// untracked, ``group`` is 0-based (thesis group 1 = 0).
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

    /// Feedback of the last period (None before the first step).
    fn feedback(&self) -> Option<PyFeedback> {
        self.inner.feedback().map(|inner| PyFeedback { inner })
    }

    /// Ends the session and closes the recording; its summary (``path`` and the message
    /// counts ``input``, ``state``, ``feedback``, ``tf``, ``dropped``), if recording.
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

    /// The session itself.
    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    /// Finishes the session; an exception in the block propagates.
    #[pyo3(signature = (*_args))]
    fn __exit__(&mut self, _args: &Bound<'_, pyo3::types::PyTuple>) -> PyResult<bool> {
        self.finish()?;
        Ok(false)
    }

    /// Number of joints.
    #[getter]
    fn dof(&self) -> usize {
        self.inner.chain().dof()
    }

    /// Control period, s.
    #[getter]
    fn period(&self) -> f64 {
        self.inner.period()
    }

    /// Simulated time, s.
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    /// The joints' URDF names, base to tip.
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
