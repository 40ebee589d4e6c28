//! Rust errors → the `selfmotion.errors` hierarchy (defined in Python, so classes can also derive
//! from the matching built-in: `ValueError`, `TimeoutError`, `OSError`).

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyType;

use selfmotion_kinematics::{GroupError, KinematicsError, ModelError};
use selfmotion_server::ConfigError;
use selfmotion_server::apps::session::SessionError;
use selfmotion_server::ipc::client::ClientError;
use selfmotion_server::record::RecorderError;
use selfmotion_server::record::reader::LogError;
use selfmotion_server::robot::BackendError;
use selfmotion_server::study::metrics::MetricsError;
use selfmotion_server::wire::StateError;

/// An instance of `selfmotion.errors.<class>` with `message`.
pub fn raise(class: &str, message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| {
        let ty = py
            .import("selfmotion.errors")
            .and_then(|m| m.getattr(class))
            .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from));
        match ty {
            Ok(ty) => PyErr::from_type(ty, message),
            // The package is not importable (the module was loaded on its own): plain RuntimeError.
            Err(_) => pyo3::exceptions::PyRuntimeError::new_err(message),
        }
    })
}

/// `ValueError` naming the argument.
pub fn value_error(arg: &str, reason: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("`{arg}`: {reason}"))
}

/// `TypeError` naming the argument.
pub fn type_error(arg: &str, reason: impl std::fmt::Display) -> PyErr {
    PyTypeError::new_err(format!("`{arg}`: {reason}"))
}

/// A kinematics query error for argument `arg`.
pub fn kinematics(arg: &str, e: KinematicsError) -> PyErr {
    value_error(arg, e)
}

/// A robot-model error.
pub fn model(e: ModelError) -> PyErr {
    raise("ModelError", e.to_string())
}

/// A joint-group error.
pub fn group(e: GroupError) -> PyErr {
    raise("ConfigError", e.to_string())
}

/// A configuration error.
pub fn config(e: ConfigError) -> PyErr {
    raise("ConfigError", e.to_string())
}

/// A backend error.
pub fn backend(e: BackendError) -> PyErr {
    raise("BackendError", e.to_string())
}

/// A recording error.
pub fn recorder(e: RecorderError) -> PyErr {
    raise("RecordingError", e.to_string())
}

/// A state-decoding error.
pub fn snapshot(e: StateError) -> PyErr {
    raise("ProtocolError", e.to_string())
}

/// A session error.
pub fn session(e: SessionError) -> PyErr {
    match e {
        SessionError::Config(e) => config(e),
        SessionError::Backend(e) => backend(e),
        SessionError::Recorder(e) => recorder(e),
        SessionError::State(e) => snapshot(e),
        SessionError::InvalidArgument { name, reason } => value_error(name, reason),
        SessionError::Finished => raise("SessionFinishedError", "the session is finished"),
        other => raise("SelfmotionError", other.to_string()),
    }
}

/// A client error.
pub fn client(e: ClientError) -> PyErr {
    match e {
        ClientError::Timeout { .. } => raise("ServerTimeoutError", e.to_string()),
        ClientError::InvalidArgument { name, reason } => value_error(name, reason),
        ClientError::State(e) => snapshot(e),
        other => raise("IpcError", other.to_string()),
    }
}

/// A log-reading error.
pub fn log(e: LogError) -> PyErr {
    match e {
        LogError::Io { .. } => raise("LogFileError", e.to_string()),
        other => raise("LogError", other.to_string()),
    }
}

/// A metrics error.
pub fn metrics(e: MetricsError) -> PyErr {
    raise("MetricsError", e.to_string())
}
