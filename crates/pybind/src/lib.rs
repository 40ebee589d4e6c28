//! Python bindings of selfmotion: conversions and error mapping only; the logic lives in
//! `selfmotion-kinematics` and `selfmotion-server`. Imported as `selfmotion._native` by the
//! `selfmotion` package (`python/selfmotion`), whose `.pyi` stubs document the interface.

mod client;
mod conv;
mod errors;
mod kinematics;
mod session;

use std::collections::BTreeMap;
use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use selfmotion_server::record::reader as log;
use selfmotion_server::study::metrics;
use selfmotion_server::wire as protocol;

use conv::{array1, array2, floats, point, points};

/// `read_log`'s result: tables by topic, metadata records, whether the file was cut short.
type LogTuple<'py> = (
    Bound<'py, PyDict>,
    BTreeMap<String, BTreeMap<String, String>>,
    bool,
);

/// `trajectory_accuracy`'s result: TA, barycentres, per-plane errors, empty planes.
type AccuracyTuple<'py> = (
    f64,
    Bound<'py, PyAny>,
    Bound<'py, PyArray1<f64>>,
    Vec<usize>,
);

/// One message layout: name, type name, size, align, fields (name, offset, size).
type LayoutTuple = (String, String, usize, usize, Vec<(String, usize, usize)>);

/// Reads an MCAP recording (only ``topics`` if given): ``({topic: (log times ns, {column:
/// values}, {text column: values})}, {metadata name: {key: value}}, truncated)``.
/// :func:`selfmotion.read_log` builds DataFrames of it.
#[pyfunction]
#[pyo3(signature = (path, topics=None))]
fn read_log<'py>(
    py: Python<'py>,
    path: PathBuf,
    topics: Option<Vec<String>>,
) -> PyResult<LogTuple<'py>> {
    let topics = topics.unwrap_or_default();
    let names: Vec<&str> = topics.iter().map(String::as_str).collect();
    let log = log::read_log(&path, &names).map_err(errors::log)?;
    let channels = PyDict::new(py);
    for (topic, table) in &log.channels {
        let columns = PyDict::new(py);
        for (name, values) in &table.columns {
            columns.set_item(name, array1(py, values))?;
        }
        let text = PyDict::new(py);
        for (name, values) in &table.text {
            text.set_item(name, values)?;
        }
        let times: Vec<i64> = table.log_time.iter().map(|&t| t as i64).collect();
        channels.set_item(topic, (PyArray1::from_vec(py, times), columns, text))?;
    }
    Ok((channels, log.metadata, log.truncated))
}

/// The channels a recording has: ``{topic: (schema name, JSON schema text)}``.
#[pyfunction]
fn recording_schemas() -> BTreeMap<&'static str, (&'static str, String)> {
    selfmotion_server::record::channel_schemas()
        .into_iter()
        .map(|(topic, name, schema)| (topic, (name, schema)))
        .collect()
}

/// Trajectory accuracy of a (k, 3) path between two points: ``(TA m, barycentres (planes,
/// 3) with NaN rows for empty planes, per-plane errors (planes,), the empty planes)``.
#[pyfunction]
fn trajectory_accuracy<'py>(
    py: Python<'py>,
    path: &Bound<'py, PyAny>,
    start: &Bound<'py, PyAny>,
    end: &Bound<'py, PyAny>,
    planes: usize,
    tolerance: f64,
) -> PyResult<AccuracyTuple<'py>> {
    let path = points(path, "path")?;
    let ta = metrics::trajectory_accuracy(
        &path,
        &point(start, "start")?,
        &point(end, "end")?,
        planes,
        tolerance,
    )
    .map_err(errors::metrics)?;
    let mut bary = Vec::with_capacity(planes * 3);
    for b in &ta.barycentres {
        match b {
            Some(b) => bary.extend_from_slice(b.as_slice()),
            None => bary.extend_from_slice(&[f64::NAN; 3]),
        }
    }
    let errs: Vec<f64> = ta.errors.iter().map(|e| e.unwrap_or(f64::NAN)).collect();
    Ok((
        ta.value,
        array2(py, ta.barycentres.len(), 3, bary)?,
        array1(py, &errs),
        ta.empty_planes,
    ))
}

/// Completion time, s: from the last moment the path leaves the start sphere (of
/// ``radius``) to the first moment it is inside the end sphere; ``None`` if it never gets
/// there.
#[pyfunction]
fn completion_time(
    path: &Bound<'_, PyAny>,
    times: &Bound<'_, PyAny>,
    start: &Bound<'_, PyAny>,
    end: &Bound<'_, PyAny>,
    radius: f64,
) -> PyResult<Option<f64>> {
    let path = points(path, "path")?;
    let (times, _) = floats(times, "times", &[None])?;
    metrics::completion_time(
        &path,
        &times,
        &point(start, "start")?,
        &point(end, "end")?,
        radius,
    )
    .map_err(errors::metrics)
}

/// Work per sampling interval on a hand controller of ``mass`` kg moved along (k, 3)
/// ``positions`` at ``times`` (the thesis' eq. 16), J.
#[pyfunction]
fn effort_samples<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    times: &Bound<'py, PyAny>,
    mass: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let positions = points(positions, "device_positions")?;
    let (times, _) = floats(times, "times", &[None])?;
    let w = metrics::effort_samples(&positions, &times, mass).map_err(errors::metrics)?;
    Ok(array1(py, &w))
}

/// Van der Laan ``(usefulness, satisfaction)``, −2..+2, of nine answers coded +2 (the box
/// next to the left word) … −2 as on the form; items 3, 6 and 8 are mirrored.
#[pyfunction]
fn van_der_laan(answers: &Bound<'_, PyAny>) -> PyResult<(f64, f64)> {
    let (a, _) = floats(answers, "answers", &[Some(9)])?;
    let a: [f64; 9] = a.try_into().expect("shape checked");
    let r = metrics::van_der_laan(&a).map_err(errors::metrics)?;
    Ok((r.usefulness, r.satisfaction))
}

/// [(rust name, iceoryx2 type name, size, align, [(field, offset, size)])].
#[pyfunction]
fn message_layouts() -> Vec<LayoutTuple> {
    protocol::layouts()
        .into_iter()
        .map(|l| {
            (
                l.name.to_owned(),
                l.type_name.to_owned(),
                l.size,
                l.align,
                l.fields
                    .iter()
                    .map(|f| (f.name.to_owned(), f.offset, f.size))
                    .collect(),
            )
        })
        .collect()
}

/// Status names and their wire numbers.
#[pyfunction]
fn status_codes() -> BTreeMap<&'static str, u32> {
    selfmotion_server::StatusCode::ALL
        .iter()
        .map(|c| (c.as_str(), *c as u32))
        .collect()
}

/// The thesis' task: name, description, q_start, start, end, sphere_radius, hand_speed
/// (radians, metres, m/s; ``start`` is the flange at ``q_start`` on the iiwa 7).
#[pyfunction]
fn thesis_scenario<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let scenario = selfmotion_server::Scenario::thesis();
    let chain = selfmotion_kinematics::Chain::iiwa7();
    let (start, end) = scenario
        .path(&chain)
        .map_err(|e| errors::raise("ConfigError", e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("name", &scenario.name)?;
    d.set_item("description", &scenario.description)?;
    d.set_item("q_start", array1(py, &scenario.q_start()))?;
    d.set_item("start", array1(py, start.as_slice()))?;
    d.set_item("end", array1(py, end.as_slice()))?;
    d.set_item("sphere_radius", scenario.sphere_radius)?;
    d.set_item("hand_speed", scenario.hand_speed)?;
    Ok(d)
}

/// Runs the ``selfmotion`` command line in this process (``argv[0]`` is the program name)
/// and returns its exit code: the entry point of the ``selfmotion`` console script and of
/// ``python -m selfmotion``. The real-time loop runs as in the binary, without the GIL.
#[pyfunction]
fn main(py: Python<'_>, argv: Vec<std::ffi::OsString>) -> u8 {
    py.detach(|| selfmotion_server::cli::main(argv))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<kinematics::PyKinematics>()?;
    m.add_class::<session::PyHand>()?;
    m.add_class::<session::PyState>()?;
    m.add_class::<session::PyFeedback>()?;
    m.add_class::<session::PySession>()?;
    m.add_class::<client::PyClient>()?;
    m.add_function(wrap_pyfunction!(read_log, m)?)?;
    m.add_function(wrap_pyfunction!(recording_schemas, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory_accuracy, m)?)?;
    m.add_function(wrap_pyfunction!(completion_time, m)?)?;
    m.add_function(wrap_pyfunction!(effort_samples, m)?)?;
    m.add_function(wrap_pyfunction!(van_der_laan, m)?)?;
    m.add_function(wrap_pyfunction!(message_layouts, m)?)?;
    m.add_function(wrap_pyfunction!(status_codes, m)?)?;
    m.add_function(wrap_pyfunction!(thesis_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(main, m)?)?;
    m.add("IIWA7_URDF", selfmotion_kinematics::IIWA7_URDF)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
