//! Adapters from Python values to engine types; every failure names the field.

use graindem::{Mat3, Vec3};
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::value_error;

/// An (N, 3) float64 array as vectors.
pub fn vectors(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<Vec3>> {
    let arr: PyReadonlyArray2<'_, f64> = obj
        .extract()
        .map_err(|_| value_error(field, "must be a 2-D float64 array of shape (N, 3)"))?;
    let a = arr.as_array();
    if a.ncols() != 3 {
        return Err(value_error(
            field,
            format!("has shape {:?}, expected (N, 3)", a.shape()),
        ));
    }
    Ok(a.rows()
        .into_iter()
        .map(|r| Vec3::new(r[0], r[1], r[2]))
        .collect())
}

/// A 1-D float64 array.
pub fn scalars(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let arr: PyReadonlyArray1<'_, f64> = obj
        .extract()
        .map_err(|_| value_error(field, "must be a 1-D float64 array"))?;
    Ok(arr.as_array().to_vec())
}

/// A 1-D uint32 array.
pub fn indices(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<u32>> {
    let arr: PyReadonlyArray1<'_, u32> = obj
        .extract()
        .map_err(|_| value_error(field, "must be a 1-D uint32 array"))?;
    Ok(arr.as_array().to_vec())
}

/// A 1-D bool array.
pub fn flags(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<bool>> {
    let arr: PyReadonlyArray1<'_, bool> = obj
        .extract()
        .map_err(|_| value_error(field, "must be a 1-D bool array"))?;
    Ok(arr.as_array().to_vec())
}

/// A (3, 3) float64 array.
pub fn matrix(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<Mat3> {
    let arr: PyReadonlyArray2<'_, f64> = obj
        .extract()
        .map_err(|_| value_error(field, "must be a float64 array of shape (3, 3)"))?;
    let a = arr.as_array();
    if a.shape() != [3, 3] {
        return Err(value_error(
            field,
            format!("has shape {:?}, expected (3, 3)", a.shape()),
        ));
    }
    Ok(Mat3::from_fn(|r, c| a[[r, c]]))
}

/// A 3-vector from a sequence of three floats.
pub fn vector(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec3> {
    let v: Vec<f64> = obj
        .extract()
        .map_err(|_| value_error(field, "must be a sequence of three floats"))?;
    if v.len() != 3 {
        return Err(value_error(
            field,
            format!("has {} entries, expected 3", v.len()),
        ));
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

/// A short `repr` of a Python value for error messages.
fn shown(obj: &Bound<'_, PyAny>) -> String {
    let text = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "<unprintable>".to_string());
    if text.chars().count() > 60 {
        text.chars().take(57).chain("...".chars()).collect()
    } else {
        text
    }
}

/// A real number (a Python int or float, or anything with `__float__`).
pub fn real(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    obj.extract()
        .map_err(|_| value_error(field, format!("= {} must be a real number", shown(obj))))
}

/// An integer >= 0 that fits in 64 bits.
pub fn count(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    obj.extract().map_err(|_| {
        value_error(
            field,
            format!("= {} must be an integer in 0..=2^64-1", shown(obj)),
        )
    })
}

/// A string.
pub fn text(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<String> {
    obj.extract()
        .map_err(|_| value_error(field, format!("= {} must be a string", shown(obj))))
}

/// A dict.
pub fn dict<'py>(field: &str, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    obj.cast::<PyDict>()
        .cloned()
        .map_err(|_| value_error(field, format!("= {} must be a dict", shown(obj))))
}
