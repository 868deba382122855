//! `RandomAddition`: the Python handle of `graindem::placement::RandomAddition`, the random
//! sequential addition behind `graindem.packing.random_sample`. The candidates come from the
//! caller's numpy generator, so a seed gives the same gas as before the placement moved here.

use graindem::placement::{self, Addition};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::convert;
use crate::errors::value_error;

#[pyclass(module = "graindem._graindem")]
pub struct RandomAddition {
    inner: placement::RandomAddition,
}

#[pymethods]
impl RandomAddition {
    /// The spheres of `radius` (> 0, in placement order) in a periodic cube of edge `edge`,
    /// each allowed `max_draws` candidate centres.
    #[new]
    fn new(
        radius: &Bound<'_, PyAny>,
        edge: &Bound<'_, PyAny>,
        max_draws: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let radius = convert::scalars("radius", radius)?;
        if radius.is_empty() || radius.len() >= u32::MAX as usize {
            return Err(value_error("radius", "needs from 1 to 2**32 - 2 spheres"));
        }
        if let Some(i) = radius.iter().position(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(value_error(
                &format!("radius[{i}]"),
                format!("= {} must be a finite number > 0", radius[i]),
            ));
        }
        let edge: f64 = edge
            .extract()
            .map_err(|_| value_error("edge", "must be a number"))?;
        if !(edge.is_finite() && edge > 0.0) {
            return Err(value_error(
                "edge",
                format!("= {edge} must be a finite number > 0"),
            ));
        }
        let max_draws = usize::try_from(convert::count("max_draws", max_draws)?)
            .ok()
            .filter(|&m| m > 0)
            .ok_or_else(|| value_error("max_draws", "must be from 1 to 2**64 - 1"))?;
        Ok(Self {
            inner: placement::RandomAddition::new(radius, edge, max_draws),
        })
    }

    /// Tries the (M, 3) `candidates` in order; returns (used, state, sphere): state is
    /// 'complete', 'pending' (more candidates needed) or 'no_room', with the index in the
    /// placement order of the sphere that found no place (else None).
    fn add(
        &mut self,
        py: Python<'_>,
        candidates: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<(usize, &'static str, Option<usize>)> {
        let a = candidates.as_array();
        if a.ncols() != 3 {
            return Err(value_error(
                "candidates",
                format!("has shape {:?}, expected (M, 3)", a.shape()),
            ));
        }
        let points: Vec<[f64; 3]> = a.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
        let inner = &mut self.inner;
        let (used, state) = py.detach(|| inner.add(&points));
        Ok(match state {
            Addition::Complete => (used, "complete", None),
            Addition::Pending => (used, "pending", None),
            Addition::NoRoom { sphere, .. } => (used, "no_room", Some(sphere)),
        })
    }

    /// How many spheres are placed.
    #[getter]
    fn placed(&self) -> usize {
        self.inner.positions().len()
    }

    /// The centres placed so far, (K, 3), in placement order.
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let x = self.inner.positions();
        Array2::from_shape_fn((x.len(), 3), |(i, k)| x[i][k]).into_pyarray(py)
    }
}
