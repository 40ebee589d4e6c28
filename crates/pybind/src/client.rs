//! `selfmotion.Client`: an operator client of a running `selfmotion serve`.

use std::path::PathBuf;
use std::time::Duration;

use pyo3::prelude::*;
use selfmotion_server::ipc::client::Client;

use crate::errors::{self, value_error};
use crate::session::{PyFeedback, PyState, group, hand, load_config};

/// An operator client of a running ``selfmotion serve`` (iceoryx2, same machine).
///
/// Args:
///     timeout: how long to wait for the server and for each state, s (0 < timeout ≤ 3600).
///     config: the server's configuration TOML file (for its service names and robot).
///     config_toml: the same as text.
///
/// Raises:
///     selfmotion.errors.ServerTimeoutError: (a ``TimeoutError``) no server within ``timeout``.
#[pyclass(name = "Client", module = "selfmotion._native", unsendable)]
pub struct PyClient {
    inner: Option<Client>,
}

impl PyClient {
    fn client(&mut self) -> PyResult<&mut Client> {
        self.inner
            .as_mut()
            .ok_or_else(|| errors::raise("IpcError", "the client is closed"))
    }
}

/// A value taken into [`Python::detach`] and back on the thread that holds it. `detach` runs its
/// closure on the calling thread, so the client's iceoryx2 ports (not `Send`) never cross threads;
/// the class is `unsendable`, so pyo3 refuses any other thread's access to it, and the `&mut`
/// borrow held meanwhile refuses a second call from this one. Waiting with the GIL released lets
/// the process's other Python threads run: a thread watching states must not starve the one that
/// drives the hand.
struct SameThread<T>(T);

// SAFETY: see the type's documentation — the value is used only on the thread that created it.
unsafe impl<T> Send for SameThread<T> {}

impl<T> SameThread<T> {
    /// The value (a method, so a closure captures the wrapper, not its field).
    fn get(self) -> T {
        self.0
    }
}

/// Runs `f` with the GIL released, on this thread (see [`SameThread`]).
fn detached<T>(py: Python<'_>, f: impl FnOnce() -> T) -> T {
    let f = SameThread(f);
    py.detach(move || SameThread(f.get()())).get()
}

#[pymethods]
impl PyClient {
    #[new]
    #[pyo3(signature = (timeout=1.0, config=None, *, config_toml=None))]
    fn new(
        py: Python<'_>,
        timeout: f64,
        config: Option<PathBuf>,
        config_toml: Option<&str>,
    ) -> PyResult<Self> {
        if !(timeout.is_finite() && timeout > 0.0 && timeout <= 3600.0) {
            return Err(value_error(
                "timeout",
                format!("must lie in (0, 3600] s, got {timeout}"),
            ));
        }
        let cfg = load_config(config, config_toml)?;
        let chain = cfg.chain().map_err(errors::config)?;
        let inner = detached(py, || {
            Client::connect(&cfg.services, Duration::from_secs_f64(timeout), chain)
        })
        .map_err(errors::client)?;
        Ok(PyClient { inner: Some(inner) })
    }

    /// Publishes one operator input; returns its sequence number.
    ///
    /// The first client whose input is accepted owns control; others are refused (they watch)
    /// until the owner releases it or sends nothing for the input timeout (0.1 s).
    #[pyo3(signature = (right=None, left=None, group=None))]
    fn send(
        &mut self,
        right: Option<&Bound<'_, PyAny>>,
        left: Option<&Bound<'_, PyAny>>,
        group: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<u64> {
        let right = hand(right, "right")?;
        let left = hand(left, "left")?;
        let group = self::group(group)?;
        self.client()?
            .send(right, left, group)
            .map_err(errors::client)
    }

    /// Gives control back at once, so another client may take it.
    fn release(&mut self) -> PyResult<()> {
        self.client()?.release().map_err(errors::client)
    }

    /// The newest state (waits up to the timeout for one newer than the last returned).
    fn state(&mut self, py: Python<'_>) -> PyResult<PyState> {
        let client = self.client()?;
        let inner = detached(py, || client.state()).map_err(errors::client)?;
        Ok(PyState { inner })
    }

    /// The newest feedback (waits up to the timeout for a new one).
    fn feedback(&mut self, py: Python<'_>) -> PyResult<PyFeedback> {
        let client = self.client()?;
        let inner = detached(py, || client.feedback()).map_err(errors::client)?;
        Ok(PyFeedback { inner })
    }

    /// This client's id (the state's owner while it holds control).
    #[getter]
    fn client_id(&mut self) -> PyResult<u64> {
        Ok(self.client()?.client_id())
    }

    /// Number of joints of the server's robot.
    #[getter]
    fn dof(&mut self) -> PyResult<usize> {
        Ok(self.client()?.chain().dof())
    }

    /// Gives control back and releases the shared-memory ports; later calls raise
    /// :class:`selfmotion.errors.IpcError`.
    fn close(&mut self) {
        if let Some(c) = self.inner.as_mut() {
            let _ = c.release();
        }
        self.inner = None;
    }

    /// The client itself.
    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    /// Closes the client; an exception in the block propagates.
    #[pyo3(signature = (*_args))]
    fn __exit__(&mut self, _args: &Bound<'_, pyo3::types::PyTuple>) -> bool {
        self.close();
        false
    }
}
