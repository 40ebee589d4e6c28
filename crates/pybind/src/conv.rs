//! numpy ⇄ Rust conversions with argument-naming errors.

use numpy::{
    PyArray1, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{type_error, value_error};

/// `obj` as a float64 numpy array: float64 as it is; any other real dtype (floats, signed and
/// unsigned integers) converted; booleans, complex numbers and objects refused.
fn float64_array<'py>(
    obj: &Bound<'py, PyAny>,
    array: &Bound<'py, PyUntypedArray>,
    arg: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let f64_type = numpy::dtype::<f64>(obj.py());
    let dtype = array.dtype();
    let converted = if dtype.is_equiv_to(&f64_type) {
        obj.clone()
    } else if matches!(dtype.kind(), b'f' | b'i' | b'u') {
        obj.call_method1("astype", (f64_type,))?
    } else {
        return Err(type_error(
            arg,
            format!("expected an array of real numbers, got dtype {dtype}"),
        ));
    };
    converted
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| type_error(arg, "expected an array of real numbers"))
}

/// Reads `obj` as float64 values with shape `shape` (`None` = any length along that axis),
/// flattened in row-major order. numpy arrays of any real dtype are converted to float64; other
/// sequences must hold numbers.
pub fn floats(
    obj: &Bound<'_, PyAny>,
    arg: &str,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let (data, got) = if let Ok(array) = obj.cast::<PyUntypedArray>() {
        let typed = float64_array(obj, array, arg)?;
        let view = typed.readonly();
        let view = view.as_array();
        (
            view.iter().copied().collect::<Vec<f64>>(),
            view.shape().to_vec(),
        )
    } else {
        match shape.len() {
            1 => {
                let v: Vec<f64> = obj
                    .extract()
                    .map_err(|_| type_error(arg, "expected an array or a sequence of numbers"))?;
                let n = v.len();
                (v, vec![n])
            }
            2 => {
                let rows: Vec<Vec<f64>> = obj.extract().map_err(|_| {
                    type_error(
                        arg,
                        "expected a 2-D array or a sequence of sequences of numbers",
                    )
                })?;
                let cols = rows.first().map_or(0, Vec::len);
                if rows.iter().any(|r| r.len() != cols) {
                    return Err(value_error(arg, "rows differ in length"));
                }
                let n = rows.len();
                (rows.into_iter().flatten().collect(), vec![n, cols])
            }
            _ => return Err(type_error(arg, "unsupported dimensionality")),
        }
    };
    let fits = got.len() == shape.len()
        && got
            .iter()
            .zip(shape)
            .all(|(g, s)| s.is_none_or(|s| s == *g));
    if !fits {
        let want: Vec<String> = shape
            .iter()
            .map(|s| s.map_or("n".to_owned(), |s| s.to_string()))
            .collect();
        let tuple = |v: Vec<String>| match v.len() {
            1 => format!("({},)", v[0]),
            _ => format!("({})", v.join(", ")),
        };
        let got = tuple(got.iter().map(ToString::to_string).collect());
        return Err(value_error(
            arg,
            format!("expected shape {}, got {got}", tuple(want)),
        ));
    }
    Ok((data, got))
}

/// A 1-D vector of exactly `n` finite values.
pub fn vector(obj: &Bound<'_, PyAny>, arg: &str, n: usize) -> PyResult<Vec<f64>> {
    let (v, _) = floats(obj, arg, &[Some(n)])?;
    finite(&v, arg)?;
    Ok(v)
}

/// Joint configurations: one (shape `(n,)`, `batched` false) or a batch (`(m, n)`, true), each
/// of exactly `n` finite values.
pub fn configurations(
    obj: &Bound<'_, PyAny>,
    arg: &str,
    n: usize,
) -> PyResult<(Vec<Vec<f64>>, bool)> {
    let ndim = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a.ndim(),
        // A sequence whose first element is itself a sequence is a batch.
        Err(_) => match obj.get_item(0) {
            Ok(first)
                if !first.is_instance_of::<pyo3::types::PyString>() && first.len().is_ok() =>
            {
                2
            }
            _ => 1,
        },
    };
    if ndim == 2 {
        let (v, _) = floats(obj, arg, &[None, Some(n)])?;
        finite(&v, arg)?;
        Ok((
            v.chunks_exact(n.max(1)).map(<[f64]>::to_vec).collect(),
            true,
        ))
    } else {
        Ok((vec![vector(obj, arg, n)?], false))
    }
}

/// An (n, 3) array of points.
pub fn points(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<Vec<nalgebra::Vector3<f64>>> {
    let (v, _) = floats(obj, arg, &[None, Some(3)])?;
    Ok(v.chunks_exact(3)
        .map(|c| nalgebra::Vector3::new(c[0], c[1], c[2]))
        .collect())
}

/// A 3-vector.
pub fn point(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<nalgebra::Vector3<f64>> {
    let v = vector(obj, arg, 3)?;
    Ok(nalgebra::Vector3::new(v[0], v[1], v[2]))
}

/// Refuses NaN and infinities.
pub fn finite(v: &[f64], arg: &str) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(value_error(
            arg,
            format!("element {i} is not finite ({})", v[i]),
        )),
        None => Ok(()),
    }
}

/// A new 1-D float64 array.
pub fn array1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// A new float64 array of `shape` from row-major data.
pub fn array_nd<'py>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, data).reshape(shape)?.into_any())
}

/// A new 2-D float64 array from row-major data.
pub fn array2<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    data: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, data)
        .reshape([rows, cols])?
        .into_any())
}

/// A new 2-D float64 array from any nalgebra matrix (or view).
pub fn matrix<'py, R, C, S>(
    py: Python<'py>,
    m: &nalgebra::Matrix<f64, R, C, S>,
) -> PyResult<Bound<'py, PyAny>>
where
    R: nalgebra::Dim,
    C: nalgebra::Dim,
    S: nalgebra::RawStorage<f64, R, C>,
{
    let (rows, cols) = m.shape();
    let data = (0..rows)
        .flat_map(|r| (0..cols).map(move |c| m[(r, c)]))
        .collect();
    array2(py, rows, cols, data)
}

/// A 4×4 homogeneous transform.
pub fn pose<'py>(
    py: Python<'py>,
    iso: &nalgebra::IsometryMatrix3<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    matrix(py, &iso.to_homogeneous())
}
