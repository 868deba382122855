//! `graindem._graindem`: the thin native module behind the `graindem` Python package.

mod convert;
mod engine;
mod errors;
mod placement;

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;

/// Mean time in nanoseconds a cache line takes to pass from one core to another and back,
/// measured by two threads bouncing a counter `rounds` times (`graindem::cpu::line_round_trip`).
/// On the benchmark host a long round trip went with a small gain from a second thread of one
/// simulation in some measurements and not in others (`docs/decisions.md`); a reading
/// describes its own moment only.
#[pyfunction]
#[pyo3(signature = (rounds = None))]
fn core_round_trip_ns(py: Python<'_>, rounds: Option<&Bound<'_, PyAny>>) -> PyResult<f64> {
    let rounds = rounds.map_or(Ok(100_000), |r| convert::count("rounds", r))?;
    let rounds = u32::try_from(rounds)
        .ok()
        .filter(|&r| r > 0)
        .ok_or_else(|| errors::value_error("rounds", "must be from 1 to 2**32 - 1"))?;
    py.detach(|| graindem::cpu::line_round_trip(rounds))
        .map(|t| t.as_secs_f64() * 1e9)
        .map_err(|e| PyOSError::new_err(format!("core_round_trip_ns: {e}")))
}

/// x³ of each value of the 1-D float64 array `x`, by the C library's `pow` (`f64::powf` calls
/// it): the bits of Python's `math.pow` and of numpy's baseline `x**3` on every processor, where
/// numpy's AVX-512 loop differs in the last bit for some inputs (`graindem.portable`).
#[pyfunction]
fn cubes<'py>(py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = convert::scalars("x", x)?;
    let cubed: Vec<f64> = py.detach(|| x.iter().map(|v| v.powf(3.0)).collect());
    Ok(cubed.into_pyarray(py))
}

#[pymodule]
fn _graindem(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<engine::Engine>()?;
    m.add_class::<placement::RandomAddition>()?;
    m.add_function(wrap_pyfunction!(core_round_trip_ns, m)?)?;
    m.add_function(wrap_pyfunction!(cubes, m)?)?;
    m.add(
        "InstabilityError",
        m.py().get_type::<errors::InstabilityError>(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
