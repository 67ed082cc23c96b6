//! Thin PyO3 bindings of `mechanopore-core`: they only convert (JSON model → `Model`, numpy arrays
//! ↔ vectors, core errors → Python exceptions carrying the field) and call one core function.
//! `Engine.run` releases the GIL for the whole chunk.

use mechanopore_core as core;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

pyo3::create_exception!(
    _core,
    ModelError,
    PyValueError,
    "A model value is invalid: args = (message, field)."
);
pyo3::create_exception!(
    _core,
    StateError,
    PyValueError,
    "The particle state is invalid: args = (message, field)."
);
pyo3::create_exception!(
    _core,
    BlowUpError,
    PyRuntimeError,
    "The integration blew up: args = (message, step, particle id)."
);

fn to_py(e: core::Error) -> PyErr {
    let msg = e.to_string();
    match e {
        core::Error::InvalidModel { field, .. } => ModelError::new_err((msg, field)),
        core::Error::InvalidState { field, .. } => StateError::new_err((msg, field)),
        core::Error::BlowUp { step, id, .. } => BlowUpError::new_err((msg, step, id)),
    }
}

/// Three numpy arrays: fx, fy, torque.
type Forces<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// Four numpy arrays: x, y, vx, vy.
type Kinematics<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

fn vec_f64(a: Option<PyReadonlyArray1<'_, f64>>, n: usize) -> PyResult<Vec<f64>> {
    match a {
        Some(a) => Ok(a.as_slice()?.to_vec()),
        None => Ok(vec![0.0; n]),
    }
}

/// A running FDPD simulation (see `mechanopore_core::Engine`).
#[pyclass(module = "mechanopore._core")]
struct Engine {
    inner: core::Engine,
}

#[pymethods]
impl Engine {
    /// Builds an engine from the JSON model and the particle arrays. Without `fx`, `fy`, `torque`
    /// the forces are evaluated now; with them (a checkpoint) they are taken as given. `x_ref`,
    /// `y_ref` (a checkpoint's, both or neither) are the positions of the last neighbour-list
    /// rebuild: with them the engine rebuilds that list, so the run continues bitwise; without
    /// them it rebuilds from the positions. The engine sorts the arrays into its cell order.
    #[new]
    #[pyo3(signature = (model_json, x, y, vx, vy, spin, id, kind, step=0, threads=1, fx=None, fy=None, torque=None, x_ref=None, y_ref=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        model_json: &str,
        x: PyReadonlyArray1<'_, f64>,
        y: PyReadonlyArray1<'_, f64>,
        vx: PyReadonlyArray1<'_, f64>,
        vy: PyReadonlyArray1<'_, f64>,
        spin: PyReadonlyArray1<'_, f64>,
        id: PyReadonlyArray1<'_, u32>,
        kind: PyReadonlyArray1<'_, u8>,
        step: u64,
        threads: usize,
        fx: Option<PyReadonlyArray1<'_, f64>>,
        fy: Option<PyReadonlyArray1<'_, f64>>,
        torque: Option<PyReadonlyArray1<'_, f64>>,
        x_ref: Option<PyReadonlyArray1<'_, f64>>,
        y_ref: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let model = core::Model::from_json(model_json).map_err(to_py)?;
        let n = x.as_slice()?.len();
        let recompute = fx.is_none() || fy.is_none() || torque.is_none();
        let state = core::State {
            x: x.as_slice()?.to_vec(),
            y: y.as_slice()?.to_vec(),
            vx: vx.as_slice()?.to_vec(),
            vy: vy.as_slice()?.to_vec(),
            spin: spin.as_slice()?.to_vec(),
            fx: vec_f64(fx, n)?,
            fy: vec_f64(fy, n)?,
            torque: vec_f64(torque, n)?,
            id: id.as_slice()?.to_vec(),
            kind: kind.as_slice()?.to_vec(),
            x_ref: vec_f64(x_ref, 0)?,
            y_ref: vec_f64(y_ref, 0)?,
        };
        let inner = core::Engine::new(model, state, step, threads, recompute).map_err(to_py)?;
        Ok(Engine { inner })
    }

    /// Advances `n` steps without the GIL.
    fn run(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        let inner = &mut self.inner;
        py.detach(|| inner.run(n)).map_err(to_py)
    }

    #[getter]
    fn step(&self) -> u64 {
        self.inner.step()
    }

    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }

    /// Rebuilds of the neighbour list since this engine was built (the one at construction
    /// included).
    #[getter]
    fn list_rebuilds(&self) -> u64 {
        self.inner.list_rebuilds()
    }

    #[getter]
    fn n(&self) -> usize {
        self.inner.state().len()
    }

    /// The state as a dict of numpy arrays (engine order; `id` gives identity), the reference
    /// positions of the last list rebuild (`x_ref`, `y_ref`) and `step`.
    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.snapshot();
        let d = PyDict::new(py);
        d.set_item("x", s.x.into_pyarray(py))?;
        d.set_item("y", s.y.into_pyarray(py))?;
        d.set_item("vx", s.vx.into_pyarray(py))?;
        d.set_item("vy", s.vy.into_pyarray(py))?;
        d.set_item("spin", s.spin.into_pyarray(py))?;
        d.set_item("fx", s.fx.into_pyarray(py))?;
        d.set_item("fy", s.fy.into_pyarray(py))?;
        d.set_item("torque", s.torque.into_pyarray(py))?;
        d.set_item("id", s.id.into_pyarray(py))?;
        d.set_item("kind", s.kind.into_pyarray(py))?;
        d.set_item("x_ref", s.x_ref.into_pyarray(py))?;
        d.set_item("y_ref", s.y_ref.into_pyarray(py))?;
        d.set_item("step", self.inner.step())?;
        Ok(d)
    }

    /// Positions, velocities of the particles with the given identifiers, in that order:
    /// (x, y, vx, vy). Raises StateError for an unknown identifier.
    fn particles_by_id<'py>(
        &self,
        py: Python<'py>,
        ids: PyReadonlyArray1<'_, u32>,
    ) -> PyResult<Kinematics<'py>> {
        let st = self.inner.state();
        let max_id = st.id.iter().copied().max().unwrap_or(0) as usize;
        let mut index = vec![u32::MAX; max_id + 1];
        for (k, &id) in st.id.iter().enumerate() {
            index[id as usize] = k as u32;
        }
        let ids = ids.as_slice()?;
        let mut out: [Vec<f64>; 4] = Default::default();
        for &id in ids {
            let k = index.get(id as usize).copied().unwrap_or(u32::MAX);
            if k == u32::MAX {
                return Err(StateError::new_err((format!("id: no particle {id}"), "id")));
            }
            let k = k as usize;
            out[0].push(st.x[k]);
            out[1].push(st.y[k]);
            out[2].push(st.vx[k]);
            out[3].push(st.vy[k]);
        }
        let [x, y, vx, vy] = out;
        Ok((
            x.into_pyarray(py),
            y.into_pyarray(py),
            vx.into_pyarray(py),
            vy.into_pyarray(py),
        ))
    }

    /// Instantaneous thermodynamic sums (see `mechanopore_core::observe::Thermo`).
    fn thermo<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.inner.thermo();
        let d = PyDict::new(py);
        d.set_item("step", t.step)?;
        d.set_item("n", t.n)?;
        d.set_item("kin_x", t.kin_x)?;
        d.set_item("kin_y", t.kin_y)?;
        d.set_item("kin_rot", t.kin_rot)?;
        d.set_item("px", t.px)?;
        d.set_item("py", t.py)?;
        d.set_item("ang_mom", t.ang_mom)?;
        d.set_item("kinetic_sum", t.kinetic_sum)?;
        d.set_item("virial_sum", t.virial_sum)?;
        d.set_item("wall_crossings", t.wall_crossings)?;
        Ok(d)
    }

    fn set_dt(&mut self, dt: f64) -> PyResult<()> {
        self.inner.set_dt(dt).map_err(to_py)
    }

    fn set_body_force(&mut self, fx: f64, fy: f64) -> PyResult<()> {
        self.inner.set_body_force([fx, fy]).map_err(to_py)
    }

    /// Accumulate binned fields on an nx × ny grid every `every` steps.
    fn enable_fields(&mut self, nx: usize, ny: usize, every: u64) -> PyResult<()> {
        self.inner.enable_fields(nx, ny, every).map_err(to_py)
    }

    /// The field sums: dict with nx, ny, n_kinds, samples, quantities and a flat `sums` array of
    /// shape (n_kinds, 7, nx, ny) in C order; None when fields are off.
    fn fields<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(f) = self.inner.fields() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("nx", f.nx)?;
        d.set_item("ny", f.ny)?;
        d.set_item("n_kinds", f.n_kinds)?;
        d.set_item("samples", f.samples)?;
        d.set_item("quantities", core::observe::FIELD_QUANTITIES.to_vec())?;
        d.set_item("sums", PyArray1::from_slice(py, &f.sums))?;
        Ok(Some(d))
    }

    /// Restores saved field sums (flat, as returned by `fields()`) and their sample count.
    fn restore_fields(&mut self, sums: PyReadonlyArray1<'_, f64>, samples: u64) -> PyResult<()> {
        self.inner
            .restore_fields(sums.as_slice()?, samples)
            .map_err(to_py)
    }

    fn reset_fields(&mut self) {
        self.inner.reset_fields()
    }

    /// Forces (fx, fy, torque) at the current state through the neighbour list (engine order).
    fn evaluate_forces<'py>(&mut self, py: Python<'py>) -> Forces<'py> {
        let (a, b, c) = self.inner.evaluate_forces();
        (a.into_pyarray(py), b.into_pyarray(py), c.into_pyarray(py))
    }

    /// The same forces by brute force over all pairs (test oracle).
    fn evaluate_forces_bruteforce<'py>(&self, py: Python<'py>) -> Forces<'py> {
        let (a, b, c) = self.inner.evaluate_forces_bruteforce();
        (a.into_pyarray(py), b.into_pyarray(py), c.into_pyarray(py))
    }

    /// The bytes of the engine's per-particle buffers by part (their capacities): state,
    /// workspace, pair lists, cells, identifiers, capsule table, wall flags.
    fn heap_bytes(&self) -> Vec<(&'static str, usize)> {
        self.inner.heap_bytes()
    }

    /// Reflections off impermeable membranes since this engine was built:
    /// (reflections, of which needed a fallback position, particles left on the wrong side).
    fn membrane_bounces(&self) -> (u64, u64, u64) {
        self.inner.membrane_bounces()
    }

    /// Identifiers of the particles inside the ring of capsule `c` (its own beads excluded,
    /// its centre bead included), sorted.
    fn inside_capsule<'py>(
        &self,
        py: Python<'py>,
        c: usize,
    ) -> PyResult<Bound<'py, PyArray1<u32>>> {
        Ok(self
            .inner
            .inside_capsule(c)
            .map_err(to_py)?
            .into_pyarray(py))
    }

    /// Signed distance of (x, y) to every wall polyline (positive in the fluid).
    fn wall_distances(&self, x: f64, y: f64) -> Vec<f64> {
        self.inner.wall_distances(x, y)
    }
}

/// Validates a JSON model; raises ModelError naming the field.
#[pyfunction]
fn validate_model(model_json: &str) -> PyResult<()> {
    core::Model::from_json(model_json)
        .map(|_| ())
        .map_err(to_py)
}

/// One Philox4x32-10 block.
#[pyfunction]
fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    core::rng::philox4x32_10(counter, key)
}

/// Version of the core crate.
#[pyfunction]
fn core_version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Engine>()?;
    m.add_function(wrap_pyfunction!(validate_model, m)?)?;
    m.add_function(wrap_pyfunction!(philox4x32_10, m)?)?;
    m.add_function(wrap_pyfunction!(core_version, m)?)?;
    m.add("TRAJECTORY_VERSION", core::TRAJECTORY_VERSION)?;
    m.add("ModelError", m.py().get_type::<ModelError>())?;
    m.add("StateError", m.py().get_type::<StateError>())?;
    m.add("BlowUpError", m.py().get_type::<BlowUpError>())?;
    Ok(())
}
