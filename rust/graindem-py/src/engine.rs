//! `Engine`: the Python handle of a `graindem::Simulation`. Arrays cross as copies (state is
//! small next to a step's work), runs release the GIL chunk by chunk and check for Ctrl-C in
//! between, and every error maps through `errors::to_py`.

use graindem::bonds::Bond;
use graindem::contact::{
    Attraction, ContactModel, NormalModel, PairParams, PairTable, TangentialModel,
};
use graindem::fire::{FireParams, Residual};
use graindem::integrate::Integrator;
use graindem::measure;
use graindem::particles::ParticlesInit;
use graindem::periodic_box::{Boundary, PeriodicBox};
use graindem::response::ResponseParams;
use graindem::{Mat3, SceneState, Simulation, StepParams, Vec3};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert;
use crate::errors::{to_py, value_error};

fn residual_dict<'py>(py: Python<'py>, r: &Residual) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("criterion", r.criterion)?;
    d.set_item("max_force", r.max_force)?;
    d.set_item("mean_contact_force", r.mean_contact_force)?;
    d.set_item("contacts", r.contacts)?;
    Ok(d)
}

fn to_array2<'py>(py: Python<'py>, v: &[Vec3]) -> Bound<'py, PyArray2<f64>> {
    flat_to_array2(py, v.iter().flat_map(|x| [x[0], x[1], x[2]]).collect())
}

/// An (n, 3) array of a flat vector of 3n values, moved into numpy without a copy.
fn flat_to_array2<'py>(py: Python<'py>, flat: Vec<f64>) -> Bound<'py, PyArray2<f64>> {
    let rows = flat.len() / 3;
    Array2::from_shape_vec((rows, 3), flat)
        .expect("length is 3·N by construction")
        .into_pyarray(py)
}

fn to_matrix<'py>(py: Python<'py>, m: &Mat3) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((3, 3), |(r, c)| m[(r, c)]).into_pyarray(py)
}

fn to_array1<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>) -> Bound<'py, PyArray1<T>> {
    Array1::from_vec(v).into_pyarray(py)
}

fn item<'py>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(key)?
        .ok_or_else(|| value_error(key, "is missing"))
}

fn pair_table(params: &Bound<'_, PyDict>) -> PyResult<PairTable> {
    let fields = [
        "stiffness",
        "damping",
        "tangential_stiffness",
        "tangential_damping",
        "friction_static",
        "friction_dynamic",
    ];
    let mut tables: Vec<Vec<f64>> = Vec::new();
    let mut m = None;
    for f in fields {
        let obj = item(params, f)?;
        let arr: numpy::PyReadonlyArray2<'_, f64> = obj.extract().map_err(|_| {
            value_error(f, "must be a square float64 array (materials × materials)")
        })?;
        let a = arr.as_array();
        if a.nrows() != a.ncols() || m.is_some_and(|m| m != a.nrows()) {
            return Err(value_error(
                f,
                format!(
                    "has shape {:?}; every table must be the same square shape",
                    a.shape()
                ),
            ));
        }
        m = Some(a.nrows());
        tables.push(a.iter().cloned().collect());
    }
    let m = m.unwrap_or(0);
    let entries = (0..m * m)
        .map(|k| PairParams {
            stiffness: tables[0][k],
            damping: tables[1][k],
            tangential_stiffness: tables[2][k],
            tangential_damping: tables[3][k],
            friction_static: tables[4][k],
            friction_dynamic: tables[5][k],
        })
        .collect();
    PairTable::new(m, entries).map_err(to_py)
}

fn contact_model(
    normal: Option<&str>,
    tangential: &str,
    attraction: &str,
) -> PyResult<Option<ContactModel>> {
    let Some(normal) = normal else {
        return Ok(None);
    };
    let normal = match normal {
        "linear" => NormalModel::Linear,
        "hertz" => NormalModel::Hertz,
        other => {
            return Err(value_error(
                "normal",
                format!("= {other:?} is not 'linear' or 'hertz'"),
            ))
        }
    };
    let tangential = match tangential {
        "none" => TangentialModel::Frictionless,
        "linear" => TangentialModel::Linear,
        "mindlin" => TangentialModel::Mindlin,
        other => {
            return Err(value_error(
                "tangential",
                format!("= {other:?} is not 'none', 'linear' or 'mindlin'"),
            ))
        }
    };
    let attraction = match attraction {
        "allowed" => Attraction::Allowed,
        "clamped" => Attraction::Clamped,
        other => {
            return Err(value_error(
                "attraction",
                format!("= {other:?} is not 'allowed' or 'clamped'"),
            ))
        }
    };
    Ok(Some(ContactModel {
        normal,
        tangential,
        attraction,
    }))
}

fn bonds(obj: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<Bond>> {
    let Some(d) = obj else { return Ok(Vec::new()) };
    let field = |key: &str| -> PyResult<Bound<'_, PyAny>> {
        d.get_item(key)?
            .ok_or_else(|| value_error(&format!("bonds.{key}"), "is missing"))
    };
    let i = convert::indices("bonds.i", &field("i")?)?;
    let j = convert::indices("bonds.j", &field("j")?)?;
    let k = convert::scalars("bonds.stiffness", &field("stiffness")?)?;
    let l = convert::scalars("bonds.rest_length", &field("rest_length")?)?;
    let g = convert::scalars("bonds.damping", &field("damping")?)?;
    let n = i.len();
    for (name, len) in [
        ("bonds.j", j.len()),
        ("bonds.stiffness", k.len()),
        ("bonds.rest_length", l.len()),
        ("bonds.damping", g.len()),
    ] {
        if len != n {
            return Err(value_error(
                name,
                format!("has length {len}, expected {n} (one per bond)"),
            ));
        }
    }
    Ok((0..n)
        .map(|b| Bond {
            i: i[b],
            j: j[b],
            stiffness: k[b],
            rest_length: l[b],
            damping: g[b],
        })
        .collect())
}

/// The native engine. Build it through `graindem.Simulation`, which validates units and
/// materials first; this class checks every value again and names the field it rejects.
#[pyclass(module = "graindem._graindem")]
pub struct Engine {
    sim: Simulation,
}

#[pymethods]
impl Engine {
    #[new]
    #[pyo3(signature = (*, position, velocity, angular_velocity, radius, mass, material, fixed,
        pair_params, normal, tangential, attraction, dt, integrator, background_damping,
        rotational_damping, gravity, box_matrix, skin, bonds, max_overlap_fraction, threads))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        position: &Bound<'_, PyAny>,
        velocity: &Bound<'_, PyAny>,
        angular_velocity: &Bound<'_, PyAny>,
        radius: &Bound<'_, PyAny>,
        mass: &Bound<'_, PyAny>,
        material: &Bound<'_, PyAny>,
        fixed: &Bound<'_, PyAny>,
        pair_params: &Bound<'_, PyAny>,
        normal: Option<&Bound<'_, PyAny>>,
        tangential: &Bound<'_, PyAny>,
        attraction: &Bound<'_, PyAny>,
        dt: &Bound<'_, PyAny>,
        integrator: &Bound<'_, PyAny>,
        background_damping: &Bound<'_, PyAny>,
        rotational_damping: &Bound<'_, PyAny>,
        gravity: &Bound<'_, PyAny>,
        box_matrix: Option<&Bound<'_, PyAny>>,
        skin: &Bound<'_, PyAny>,
        bonds: Option<&Bound<'_, PyAny>>,
        max_overlap_fraction: &Bound<'_, PyAny>,
        threads: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let threads = usize::try_from(convert::count("threads", threads)?)
            .map_err(|_| value_error("threads", "does not fit in a machine word"))?;
        let normal = normal.map(|v| convert::text("normal", v)).transpose()?;
        let bonds = bonds.map(|v| convert::dict("bonds", v)).transpose()?;
        let init = ParticlesInit {
            position: convert::vectors("position", position)?,
            velocity: convert::vectors("velocity", velocity)?,
            angular_velocity: convert::vectors("angular_velocity", angular_velocity)?,
            radius: convert::scalars("radius", radius)?,
            mass: convert::scalars("mass", mass)?,
            material: convert::indices("material", material)?,
            fixed: convert::flags("fixed", fixed)?,
        };
        let boundary = match box_matrix {
            None => Boundary::Open,
            Some(h) => {
                Boundary::Periodic(PeriodicBox::new(convert::matrix("box", h)?).map_err(to_py)?)
            }
        };
        let params = StepParams {
            dt: convert::real("dt", dt)?,
            integrator: Integrator::from_name(&convert::text("integrator", integrator)?)
                .map_err(to_py)?,
            background_damping: convert::real("background_damping", background_damping)?,
            rotational_damping: convert::real("rotational_damping", rotational_damping)?,
            gravity: convert::vector("gravity", gravity)?,
            skin: convert::real("skin", skin)?,
            max_overlap_fraction: convert::real("max_overlap_fraction", max_overlap_fraction)?,
            threads,
        };
        let sim = Simulation::new(
            init,
            boundary,
            pair_table(&convert::dict("pair_params", pair_params)?)?,
            contact_model(
                normal.as_deref(),
                &convert::text("tangential", tangential)?,
                &convert::text("attraction", attraction)?,
            )?,
            self::bonds(bonds.as_ref())?,
            params,
        )
        .map_err(to_py)?;
        Ok(Engine { sim })
    }

    /// Advances `steps` steps, releasing the GIL for each chunk of `chunk` steps and checking
    /// for KeyboardInterrupt between chunks.
    #[pyo3(signature = (steps, chunk = None))]
    fn run(
        &mut self,
        py: Python<'_>,
        steps: &Bound<'_, PyAny>,
        chunk: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let steps = convert::count("steps", steps)?;
        let chunk = chunk
            .map_or(Ok(2000), |c| convert::count("chunk", c))?
            .max(1);
        let mut left = steps;
        while left > 0 {
            let n = left.min(chunk);
            let sim = &mut self.sim;
            py.detach(|| sim.run(n)).map_err(to_py)?;
            left -= n;
            py.check_signals()?;
        }
        Ok(())
    }

    /// Evaluates forces for the current state if they are stale (no spring is advanced twice).
    fn ensure_forces(&mut self) -> PyResult<()> {
        self.sim.ensure_forces().map_err(to_py)
    }

    /// FIRE minimisation at fixed box (`graindem::fire`), GIL released for the whole run.
    /// Returns steps, converged, criterion, max_force, mean_contact_force, contacts and
    /// energy_ratio.
    #[pyo3(signature = (*, ftol, max_steps, dt_max_factor, dt_min_factor, n_delay, f_inc, f_dec,
        alpha_start, f_alpha, max_move_fraction))]
    #[allow(clippy::too_many_arguments)]
    fn minimize_fire<'py>(
        &mut self,
        py: Python<'py>,
        ftol: f64,
        max_steps: u64,
        dt_max_factor: f64,
        dt_min_factor: f64,
        n_delay: u64,
        f_inc: f64,
        f_dec: f64,
        alpha_start: f64,
        f_alpha: f64,
        max_move_fraction: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let params = FireParams {
            ftol,
            max_steps,
            dt_max_factor,
            dt_min_factor,
            n_delay,
            f_inc,
            f_dec,
            alpha_start,
            f_alpha,
            max_move_fraction,
        };
        let sim = &mut self.sim;
        let r = py.detach(|| sim.minimize_fire(&params)).map_err(to_py)?;
        let d = residual_dict(py, &r.residual)?;
        d.set_item("steps", r.steps)?;
        d.set_item("converged", r.converged)?;
        d.set_item("energy_ratio", r.energy_ratio)?;
        Ok(d)
    }

    /// The unbalanced force of the current state from its elastic forces; the state is left
    /// as it was. Returns criterion, max_force, mean_contact_force and contacts.
    fn static_residual<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let sim = &mut self.sim;
        let r = py.detach(|| sim.static_residual()).map_err(to_py)?;
        residual_dict(py, &r)
    }

    /// Tangent stiffness by linear response (`graindem::response`), GIL released. Returns
    /// stiffness and affine_stiffness (6×6, engine stress units), the moduli bulk, shear,
    /// shear_xy and their affine counterparts, stress (3×3), removed,
    /// contacts, at_coulomb_limit, solver, asymmetry, iterations and residuals (per solve),
    /// converged.
    #[pyo3(signature = (*, rtol, max_iter))]
    fn elastic_response<'py>(
        &self,
        py: Python<'py>,
        rtol: f64,
        max_iter: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let sim = &self.sim;
        let params = ResponseParams { rtol, max_iter };
        let r = py.detach(|| sim.elastic_response(&params)).map_err(to_py)?;
        let voigt = |c: &[[f64; 6]; 6]| Array2::from_shape_fn((6, 6), |(i, j)| c[i][j]);
        let d = PyDict::new(py);
        d.set_item("stiffness", voigt(&r.stiffness).into_pyarray(py))?;
        d.set_item(
            "affine_stiffness",
            voigt(&r.affine_stiffness).into_pyarray(py),
        )?;
        let (m, a) = (r.moduli(), r.affine_moduli());
        d.set_item("bulk", m.bulk)?;
        d.set_item("shear", m.shear)?;
        d.set_item("shear_xy", m.shear_xy)?;
        d.set_item("bulk_affine", a.bulk)?;
        d.set_item("shear_affine", a.shear)?;
        d.set_item("shear_xy_affine", a.shear_xy)?;
        d.set_item("stress", to_matrix(py, &r.stress))?;
        d.set_item("removed", to_array1(py, r.removed.clone()))?;
        d.set_item("contacts", r.contacts)?;
        d.set_item("at_coulomb_limit", r.at_coulomb_limit)?;
        d.set_item("solver", r.solver.name())?;
        d.set_item("asymmetry", r.asymmetry)?;
        d.set_item(
            "iterations",
            to_array1(py, r.solves.iter().map(|s| s.iterations as u64).collect()),
        )?;
        d.set_item(
            "residuals",
            to_array1(py, r.solves.iter().map(|s| s.relative_residual).collect()),
        )?;
        d.set_item(
            "normal_residuals",
            to_array1(py, r.solves.iter().map(|s| s.normal_residual).collect()),
        )?;
        d.set_item("converged", r.solves.iter().all(|s| s.converged))?;
        Ok(d)
    }

    #[getter]
    fn n(&self) -> usize {
        self.sim.particles().len()
    }
    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }
    #[getter]
    fn step(&self) -> u64 {
        self.sim.step_count()
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.sim.params().dt
    }
    #[setter(dt)]
    fn set_dt(&mut self, dt: &Bound<'_, PyAny>) -> PyResult<()> {
        self.sim.set_dt(convert::real("dt", dt)?).map_err(to_py)
    }
    #[getter]
    fn background_damping(&self) -> f64 {
        self.sim.params().background_damping
    }
    #[setter(background_damping)]
    fn set_background_damping(&mut self, g: &Bound<'_, PyAny>) -> PyResult<()> {
        let g = convert::real("background_damping", g)?;
        self.sim.set_background_damping(g).map_err(to_py)
    }
    #[getter]
    fn rotational_damping(&self) -> f64 {
        self.sim.params().rotational_damping
    }
    #[setter(rotational_damping)]
    fn set_rotational_damping(&mut self, g: &Bound<'_, PyAny>) -> PyResult<()> {
        let g = convert::real("rotational_damping", g)?;
        self.sim.set_rotational_damping(g).map_err(to_py)
    }
    #[getter]
    fn integrator(&self) -> &'static str {
        self.sim.params().integrator.name()
    }
    /// Whether contacts can carry a tangential force (`graindem::response::network::frictional`).
    #[getter]
    fn frictional(&self) -> bool {
        graindem::response::network::frictional(&self.sim)
    }
    #[getter]
    fn neighbor_builds(&self) -> u64 {
        self.sim.neighbor_builds()
    }
    #[getter]
    fn pair_count(&self) -> usize {
        self.sim.pair_count()
    }
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_array2(py, &self.sim.particles().position)
    }
    #[getter]
    fn velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_array2(py, &self.sim.particles().velocity)
    }
    #[getter]
    fn angular_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_array2(py, &self.sim.particles().angular_velocity)
    }
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_array2(py, &self.sim.particles().force)
    }
    #[getter]
    fn torque<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_array2(py, &self.sim.particles().torque)
    }
    #[getter]
    fn radius<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, self.sim.particles().radius.clone())
    }
    #[getter]
    fn mass<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, self.sim.particles().mass.clone())
    }
    #[getter]
    fn inertia<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, self.sim.particles().inertia.clone())
    }
    #[getter]
    fn material<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        to_array1(py, self.sim.particles().material.clone())
    }
    #[getter]
    fn box_matrix<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.sim.boundary().periodic().map(|b| to_matrix(py, b.h()))
    }
    #[getter]
    fn velocity_gradient<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.sim
            .boundary()
            .periodic()
            .map(|b| to_matrix(py, b.velocity_gradient()))
    }

    fn set_velocity_gradient(&mut self, l: &Bound<'_, PyAny>) -> PyResult<()> {
        let l = convert::matrix("velocity_gradient", l)?;
        self.sim.set_velocity_gradient(l).map_err(to_py)
    }
    fn deform_box_to(&mut self, h: &Bound<'_, PyAny>) -> PyResult<()> {
        let h = convert::matrix("box", h)?;
        self.sim.deform_box_to(h).map_err(to_py)
    }
    fn set_positions(&mut self, x: &Bound<'_, PyAny>) -> PyResult<()> {
        let x = convert::vectors("position", x)?;
        self.sim.set_positions(x).map_err(to_py)
    }
    fn set_velocities(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = convert::vectors("velocity", v)?;
        self.sim.set_velocities(v).map_err(to_py)
    }
    fn set_angular_velocities(&mut self, w: &Bound<'_, PyAny>) -> PyResult<()> {
        let w = convert::vectors("angular_velocity", w)?;
        self.sim.set_angular_velocities(w).map_err(to_py)
    }
    fn clear_springs(&mut self) {
        self.sim.clear_springs();
    }

    /// Energies of the current state.
    fn energies<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = measure::energies(&self.sim);
        let d = PyDict::new(py);
        d.set_item("kinetic_translational", e.kinetic_translational)?;
        d.set_item("kinetic_rotational", e.kinetic_rotational)?;
        d.set_item("elastic_normal", e.elastic_normal)?;
        d.set_item("elastic_tangential", e.elastic_tangential)?;
        d.set_item("bonded", e.bonded)?;
        d.set_item("total", e.total())?;
        Ok(d)
    }

    /// The overlapping pairs of the last force evaluation, as arrays, filled in one pass.
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let records = measure::contacts(&self.sim);
        let k = records.len();
        let (mut i, mut j) = (Vec::with_capacity(k), Vec::with_capacity(k));
        let (mut overlap, mut normal_force) = (Vec::with_capacity(k), Vec::with_capacity(k));
        let mut branch = Vec::with_capacity(3 * k);
        let mut force = Vec::with_capacity(3 * k);
        let mut spring = Vec::with_capacity(3 * k);
        for c in records {
            i.push(c.i);
            j.push(c.j);
            overlap.push(c.overlap);
            normal_force.push(c.normal_force);
            branch.extend_from_slice(c.branch.as_slice());
            force.extend_from_slice(c.force.as_slice());
            spring.extend_from_slice(c.spring.as_slice());
        }
        let d = PyDict::new(py);
        d.set_item("i", to_array1(py, i))?;
        d.set_item("j", to_array1(py, j))?;
        d.set_item("overlap", to_array1(py, overlap))?;
        d.set_item("normal_force", to_array1(py, normal_force))?;
        d.set_item("branch", flat_to_array2(py, branch))?;
        d.set_item("force", flat_to_array2(py, force))?;
        d.set_item("spring", flat_to_array2(py, spring))?;
        Ok(d)
    }

    /// The sums a measurement takes over the contacts (`graindem::measure::contact_sums`), each
    /// value divided by its scale first (the Python side's SI): a dict of the 3×3
    /// `branch_force` and `fabric`, the count, the overlap and normal-force statistics and the
    /// contacts per particle.
    fn contact_sums<'py>(
        &self,
        py: Python<'py>,
        length_scale: f64,
        force_scale: f64,
        particle_volume: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let volume = convert::scalars("particle_volume", particle_volume)?;
        let scales = measure::Scales {
            length: length_scale,
            force: force_scale,
        };
        let s = measure::contact_sums(&self.sim, scales, &volume).map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item("count", s.count)?;
        d.set_item("branch_force", to_matrix(py, &s.branch_force))?;
        d.set_item("fabric", to_matrix(py, &s.fabric))?;
        d.set_item("max_overlap", s.max_overlap)?;
        d.set_item("mean_overlap", s.mean_overlap)?;
        d.set_item("mean_normal_force", s.mean_normal_force)?;
        d.set_item("mean_abs_normal_force", s.mean_abs_normal_force)?;
        d.set_item("contact_numbers", to_array1(py, s.contact_numbers))?;
        Ok(d)
    }

    /// The rattlers of the current contacts for a threshold of `min_contacts`
    /// (`graindem::rattlers`): a boolean array, and the number of contacts between the others.
    fn rattlers<'py>(
        &self,
        py: Python<'py>,
        min_contacts: usize,
    ) -> (Bound<'py, PyArray1<bool>>, usize) {
        let (rattler, kept) = measure::rattlers(&self.sim, min_contacts);
        (to_array1(py, rattler), kept)
    }

    /// Contact stress (1/V) Σ l ⊗ f, or None in an open domain.
    fn contact_stress<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        measure::contact_stress(&self.sim).map(|s| to_matrix(py, &s))
    }
    fn kinetic_stress<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        measure::kinetic_stress(&self.sim).map(|s| to_matrix(py, &s))
    }
    fn volume_fraction(&self) -> Option<f64> {
        measure::volume_fraction(&self.sim)
    }
    fn momentum(&self) -> (f64, f64, f64) {
        let m = measure::momentum(&self.sim);
        (m[0], m[1], m[2])
    }
    fn min_contact_time(&self) -> Option<f64> {
        self.sim.min_contact_time()
    }
    /// The integrator's time-step limit (`graindem::guard`): a dict with `dt_max`,
    /// `contact_time`, `suggested_dt` and `limited_by`, or None without interactions.
    fn stability_limit<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(l) = self.sim.stability_limit() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("dt_max", l.dt_max)?;
        d.set_item("contact_time", l.contact_time)?;
        d.set_item("suggested_dt", l.suggested_dt())?;
        d.set_item("limited_by", l.limited_by)?;
        Ok(Some(d))
    }

    /// Everything an exact restart needs, as a dict of arrays.
    fn export_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.sim.export_state();
        let d = PyDict::new(py);
        d.set_item("position", to_array2(py, &s.position))?;
        d.set_item("velocity", to_array2(py, &s.velocity))?;
        d.set_item("angular_velocity", to_array2(py, &s.angular_velocity))?;
        d.set_item("force", to_array2(py, &s.force))?;
        d.set_item("torque", to_array2(py, &s.torque))?;
        d.set_item("box", s.h.map(|h| to_matrix(py, &h)))?;
        d.set_item("velocity_gradient", to_matrix(py, &s.velocity_gradient))?;
        d.set_item("time", s.time)?;
        d.set_item("step", s.step)?;
        d.set_item(
            "spring_i",
            to_array1(py, s.springs.iter().map(|x| x.0).collect()),
        )?;
        d.set_item(
            "spring_j",
            to_array1(py, s.springs.iter().map(|x| x.1).collect()),
        )?;
        d.set_item(
            "spring",
            to_array2(py, &s.springs.iter().map(|x| x.2).collect::<Vec<_>>()),
        )?;
        d.set_item("neighbor_reference", to_array2(py, &s.neighbor_reference))?;
        d.set_item(
            "neighbor_reference_box",
            s.neighbor_reference_h.map(|h| to_matrix(py, &h)),
        )?;
        let c = &s.contacts;
        d.set_item("contact_i", to_array1(py, c.iter().map(|x| x.0).collect()))?;
        d.set_item("contact_j", to_array1(py, c.iter().map(|x| x.1).collect()))?;
        d.set_item(
            "contact_force",
            to_array2(py, &c.iter().map(|x| x.2.force).collect::<Vec<_>>()),
        )?;
        d.set_item(
            "contact_torque_i",
            to_array2(py, &c.iter().map(|x| x.2.torque_i).collect::<Vec<_>>()),
        )?;
        d.set_item(
            "contact_torque_j",
            to_array2(py, &c.iter().map(|x| x.2.torque_j).collect::<Vec<_>>()),
        )?;
        d.set_item(
            "contact_normal_force",
            to_array1(py, c.iter().map(|x| x.2.normal_force).collect()),
        )?;
        d.set_item(
            "contact_overlap",
            to_array1(py, c.iter().map(|x| x.2.overlap).collect()),
        )?;
        d.set_item("forces_valid", s.forces_valid)?;
        d.set_item("slip_pending", s.slip_pending)?;
        Ok(d)
    }

    /// Restores a state from `export_state` (of an engine built with the same particles).
    fn import_state(&mut self, d: &Bound<'_, PyAny>) -> PyResult<()> {
        let d = &convert::dict("state", d)?;
        let opt_matrix = |key: &str| -> PyResult<Option<Mat3>> {
            let v = item(d, key)?;
            if v.is_none() {
                Ok(None)
            } else {
                convert::matrix(key, &v).map(Some)
            }
        };
        let si = convert::indices("spring_i", &item(d, "spring_i")?)?;
        let sj = convert::indices("spring_j", &item(d, "spring_j")?)?;
        let sx = convert::vectors("spring", &item(d, "spring")?)?;
        if si.len() != sj.len() || si.len() != sx.len() {
            return Err(value_error(
                "spring",
                "spring_i, spring_j and spring differ in length",
            ));
        }
        let ci = convert::indices("contact_i", &item(d, "contact_i")?)?;
        let cj = convert::indices("contact_j", &item(d, "contact_j")?)?;
        let cf = convert::vectors("contact_force", &item(d, "contact_force")?)?;
        let cti = convert::vectors("contact_torque_i", &item(d, "contact_torque_i")?)?;
        let ctj = convert::vectors("contact_torque_j", &item(d, "contact_torque_j")?)?;
        let cn = convert::scalars("contact_normal_force", &item(d, "contact_normal_force")?)?;
        let co = convert::scalars("contact_overlap", &item(d, "contact_overlap")?)?;
        let k = ci.len();
        if [cj.len(), cf.len(), cti.len(), ctj.len(), cn.len(), co.len()]
            .iter()
            .any(|&l| l != k)
        {
            return Err(value_error(
                "contact_i",
                "the contact arrays differ in length",
            ));
        }
        let state = SceneState {
            position: convert::vectors("position", &item(d, "position")?)?,
            velocity: convert::vectors("velocity", &item(d, "velocity")?)?,
            angular_velocity: convert::vectors("angular_velocity", &item(d, "angular_velocity")?)?,
            force: convert::vectors("force", &item(d, "force")?)?,
            torque: convert::vectors("torque", &item(d, "torque")?)?,
            h: opt_matrix("box")?,
            velocity_gradient: convert::matrix(
                "velocity_gradient",
                &item(d, "velocity_gradient")?,
            )?,
            time: item(d, "time")?
                .extract()
                .map_err(|_| value_error("time", "must be a float"))?,
            step: item(d, "step")?
                .extract()
                .map_err(|_| value_error("step", "must be an integer >= 0"))?,
            springs: (0..si.len()).map(|k| (si[k], sj[k], sx[k])).collect(),
            neighbor_reference: convert::vectors(
                "neighbor_reference",
                &item(d, "neighbor_reference")?,
            )?,
            neighbor_reference_h: opt_matrix("neighbor_reference_box")?,
            contacts: (0..k)
                .map(|m| {
                    (
                        ci[m],
                        cj[m],
                        graindem::contact::PairForce {
                            force: cf[m],
                            torque_i: cti[m],
                            torque_j: ctj[m],
                            normal_force: cn[m],
                            overlap: co[m],
                        },
                    )
                })
                .collect(),
            forces_valid: item(d, "forces_valid")?
                .extract()
                .map_err(|_| value_error("forces_valid", "must be a bool"))?,
            slip_pending: item(d, "slip_pending")?
                .extract()
                .map_err(|_| value_error("slip_pending", "must be a bool"))?,
        };
        self.sim.import_state(state).map_err(to_py)
    }
}
