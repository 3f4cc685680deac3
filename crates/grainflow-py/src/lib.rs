//! Thin PyO3 bindings: `grainflow._core`. No physics lives here; every
//! function converts arguments, calls `grainflow_md`, and maps errors to
//! Python `ValueError`s that name the offending argument.

use grainflow_md::{
    barrier_crossing, CellGrid, CellPotential, Crossing, GridError, Params, SetupError, Simulation,
};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

/// Two and four arrays, returned to Python as tuples.
type Pair<'py, A> = (Bound<'py, A>, Bound<'py, A>);
type Quad<'py, A> = (Bound<'py, A>, Bound<'py, A>, Bound<'py, A>, Bound<'py, A>);

fn to_py_err(e: GridError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Shape (nx, ny) of the cell grid of a box lx x ly with cells of side cell_size.
#[pyfunction]
#[pyo3(signature = (lx, ly, cell_size=1.0, diameter=1.0))]
fn cell_grid_shape(lx: f64, ly: f64, cell_size: f64, diameter: f64) -> PyResult<(usize, usize)> {
    Ok(CellGrid::new(lx, ly, cell_size, diameter)
        .map_err(to_py_err)?
        .shape())
}

/// Cell-centre coordinates (xc of length nx, yc of length ny).
#[pyfunction]
#[pyo3(signature = (lx, ly, cell_size=1.0, diameter=1.0))]
fn cell_centres<'py>(
    py: Python<'py>,
    lx: f64,
    ly: f64,
    cell_size: f64,
    diameter: f64,
) -> PyResult<Pair<'py, PyArray1<f64>>> {
    let g = CellGrid::new(lx, ly, cell_size, diameter).map_err(to_py_err)?;
    let (nx, ny) = g.shape();
    let xc: Vec<f64> = (0..nx).map(|i| g.centre(i, 0).0).collect();
    let yc: Vec<f64> = (0..ny).map(|j| g.centre(0, j).1).collect();
    Ok((xc.into_pyarray(py), yc.into_pyarray(py)))
}

/// Validate cell values (shape (nx, ny), finite) for a box and return the
/// potential steps across the east and north faces of every cell:
/// (dU_east, dU_north), each of shape (nx, ny).
#[pyfunction]
#[pyo3(signature = (values, lx, ly, cell_size=1.0, diameter=1.0))]
fn potential_steps<'py>(
    py: Python<'py>,
    values: PyReadonlyArray2<'py, f64>,
    lx: f64,
    ly: f64,
    cell_size: f64,
    diameter: f64,
) -> PyResult<Pair<'py, PyArray2<f64>>> {
    let g = CellGrid::new(lx, ly, cell_size, diameter).map_err(to_py_err)?;
    let (nx, ny) = g.shape();
    let arr = values.as_array();
    if arr.shape() != [nx, ny] {
        return Err(PyValueError::new_err(format!(
            "values has shape {:?}, the cell grid is ({nx}, {ny})",
            arr.shape()
        )));
    }
    let flat: Vec<f64> = arr.iter().copied().collect(); // iter() is C (row-major) order
    let pot = CellPotential::from_values(g, flat).map_err(to_py_err)?;
    let mut east = numpy::ndarray::Array2::<f64>::zeros((nx, ny));
    let mut north = numpy::ndarray::Array2::<f64>::zeros((nx, ny));
    for i in 0..nx {
        for j in 0..ny {
            east[[i, j]] = pot.step(i, j, grainflow_md::Face::East);
            north[[i, j]] = pot.step(i, j, grainflow_md::Face::North);
        }
    }
    Ok((east.into_pyarray(py), north.into_pyarray(py)))
}

/// Crossing rule at a potential step: returns (crossed, new normal velocity).
#[pyfunction]
#[pyo3(signature = (vn, du, mass=1.0))]
fn cross_step(vn: f64, du: f64, mass: f64) -> PyResult<(bool, f64)> {
    if !(mass.is_finite() && mass > 0.0) {
        return Err(PyValueError::new_err(format!(
            "mass must be positive, got {mass}"
        )));
    }
    Ok(match barrier_crossing(vn, du, mass) {
        Crossing::Crossed { normal_velocity } => (true, normal_velocity),
        Crossing::Reflected { normal_velocity } => (false, normal_velocity),
    })
}

// One Python exception type for every engine error; its args are (kind, message, parameter)
// and `grainflow.errors.engine_error` maps the kind to grainflow's own exception classes.
pyo3::create_exception!(_core, EngineError, PyValueError);

fn setup_err(e: SetupError) -> PyErr {
    let name = match &e {
        SetupError::BadParameter { name, .. } => Some(*name),
        _ => None,
    };
    EngineError::new_err((e.kind(), e.to_string(), name))
}

/// The event-driven simulation (grainflow_md::Simulation). Thin wrapper: the
/// Python class `grainflow.md.Simulation` validates inputs and builds outputs.
#[pyclass(module = "grainflow._core")]
struct MdEngine {
    sim: Simulation,
}

#[pymethods]
impl MdEngine {
    #[new]
    #[pyo3(signature = (values, lx, ly, cell_size, alpha, delta, n, t_init, seed, mass=1.0, diameter=1.0, block=100.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        values: PyReadonlyArray2<'_, f64>,
        lx: f64,
        ly: f64,
        cell_size: f64,
        alpha: f64,
        delta: f64,
        n: usize,
        t_init: f64,
        seed: u64,
        mass: f64,
        diameter: f64,
        block: f64,
    ) -> PyResult<Self> {
        let grid = CellGrid::new(lx, ly, cell_size, diameter).map_err(to_py_err)?;
        let flat: Vec<f64> = values.as_array().iter().copied().collect();
        let pot = CellPotential::from_values(grid, flat).map_err(to_py_err)?;
        let params = Params {
            alpha,
            delta,
            mass,
            diameter,
            block,
        };
        Ok(MdEngine {
            sim: Simulation::random(params, pot, n, t_init, seed).map_err(setup_err)?,
        })
    }

    /// Restore from `to_bytes()`.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        Ok(MdEngine {
            sim: Simulation::from_bytes(data).map_err(setup_err)?,
        })
    }

    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.sim.to_bytes())
    }

    /// Advance by `duration`; the GIL is released while the engine runs.
    fn run(&mut self, py: Python<'_>, duration: f64) -> PyResult<u64> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(PyValueError::new_err(format!(
                "duration must be positive, got {duration}"
            )));
        }
        let sim = &mut self.sim;
        Ok(py.detach(|| sim.run(duration, |_| false)))
    }

    fn start_measuring(&mut self) {
        self.sim.start_measuring();
    }

    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }

    #[getter]
    fn n(&self) -> usize {
        self.sim.n()
    }

    fn counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let c = self.sim.counts();
        d.set_item("collisions", c.collisions)?;
        d.set_item("crossings", c.crossings)?;
        d.set_item("reflections", c.reflections)?;
        d.set_item("stale", c.stale)?;
        Ok(d)
    }

    fn energies(&self) -> (f64, f64) {
        self.sim.energies()
    }

    fn momentum(&self) -> (f64, f64) {
        self.sim.momentum()
    }

    fn has_overlap(&self) -> bool {
        self.sim.find_overlap().is_some()
    }

    /// (x, y, vx, vy) at the current time.
    fn state<'py>(&self, py: Python<'py>) -> Quad<'py, PyArray1<f64>> {
        let (x, y) = self.sim.positions();
        let (vx, vy) = self.sim.velocities();
        (
            x.into_pyarray(py),
            y.into_pyarray(py),
            vx.to_vec().into_pyarray(py),
            vy.to_vec().into_pyarray(py),
        )
    }

    /// Measurements up to now: dict of flat per-cell arrays and scalars.
    fn measured<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let a = self.sim.measured();
        let d = PyDict::new(py);
        d.set_item("time", a.time)?;
        d.set_item("blocks", a.blocks)?;
        d.set_item("v2", a.v2)?;
        d.set_item("v4", a.v4)?;
        d.set_item("count", a.count.into_pyarray(py))?;
        d.set_item("px", a.px.into_pyarray(py))?;
        d.set_item("py", a.py.into_pyarray(py))?;
        d.set_item("kinetic", a.kinetic.into_pyarray(py))?;
        let names = ["count", "px", "py", "kinetic"];
        for (k, name) in names.iter().enumerate() {
            d.set_item(
                format!("block_sum_{name}"),
                a.block_sum[k].clone().into_pyarray(py),
            )?;
            d.set_item(
                format!("block_sq_{name}"),
                a.block_sq[k].clone().into_pyarray(py),
            )?;
        }
        Ok(d)
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", grainflow_md::VERSION)?;
    m.add("EngineError", m.py().get_type::<EngineError>())?;
    m.add_function(wrap_pyfunction!(cell_grid_shape, m)?)?;
    m.add_function(wrap_pyfunction!(cell_centres, m)?)?;
    m.add_function(wrap_pyfunction!(potential_steps, m)?)?;
    m.add_function(wrap_pyfunction!(cross_step, m)?)?;
    m.add_class::<MdEngine>()?;
    m.add("CHECKPOINT_FORMAT", grainflow_md::engine::CHECKPOINT_FORMAT)?;
    Ok(())
}
