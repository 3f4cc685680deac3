//! Thin PyO3 bindings: `grainflow._core`. No physics lives here; every
//! function converts arguments, calls `grainflow_md`, and maps errors to
//! Python exceptions that name the offending argument: every error of the engine
//! (`grainflow_md::EngineError`) becomes `_core.EngineError` in `engine_err`, the
//! binding's own argument checks raise ValueError.
//!
//! The engine is generic over the dimension; Python sees one class, `MdEngine`, whose
//! dimension follows from the box lengths (or from the checkpoint it is restored from).

use grainflow_md::{
    barrier_crossing, checkpoint_dimension, CellGrid, CellPotential, CheckpointError, Crossing,
    EngineError as MdError, Face, HeldObstacle, Isa, Obstacle, Params, Simulation, SurfaceRule,
    WallLayer,
};
use numpy::ndarray::{Array2, ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

// One Python exception type for every engine error, a ValueError; its args are
// (kind, message, parameter), kind the fine-grained `MdError::code` ("grid",
// "bad_parameter", "checkpoint_truncated", "inelastic_collapse", ...), parameter the
// parameter at fault or None, and its str() is the message (`_core` sets `__str__`).
// `grainflow.errors.engine_error` maps the kind to grainflow's own exception classes.
pyo3::create_exception!(grainflow._core, EngineError, PyValueError);

/// `_core.EngineError` of an engine error: the one place engine errors reach Python.
fn engine_err(e: impl Into<MdError>) -> PyErr {
    let e = e.into();
    EngineError::new_err((e.code(), e.to_string(), e.parameter()))
}

/// `EngineError.__str__`: the message, not the args tuple.
const ENGINE_ERROR_STR: &std::ffi::CStr = c"def __str__(self):
    return str(self.args[1]) if len(self.args) > 1 else ValueError.__str__(self)
";

/// The box lengths as a D-array, or an error naming `lengths`.
fn lengths_of<const D: usize>(lengths: &[f64]) -> PyResult<[f64; D]> {
    lengths.try_into().map_err(|_| {
        PyValueError::new_err(format!(
            "lengths must hold {D} values, got {}",
            lengths.len()
        ))
    })
}

fn grid_of<const D: usize>(
    lengths: &[f64],
    cell_size: f64,
    diameter: f64,
) -> PyResult<CellGrid<D>> {
    CellGrid::new(lengths_of::<D>(lengths)?, cell_size, diameter).map_err(engine_err)
}

/// Run `$body` with `$grid` bound to the 2D or 3D cell grid of `$lengths`.
macro_rules! with_grid {
    ($lengths:expr, $cell:expr, $diam:expr, |$grid:ident| $body:expr) => {
        match $lengths.len() {
            2 => {
                let $grid = grid_of::<2>(&$lengths, $cell, $diam)?;
                $body
            }
            3 => {
                let $grid = grid_of::<3>(&$lengths, $cell, $diam)?;
                $body
            }
            n => Err(PyValueError::new_err(format!(
                "lengths must hold 2 or 3 values (the dimension), got {n}"
            ))),
        }
    };
}

/// Shape of the cell grid of a box with the given lengths and cells of side cell_size.
#[pyfunction]
#[pyo3(signature = (lengths, cell_size=1.0, diameter=1.0))]
fn cell_grid_shape(lengths: Vec<f64>, cell_size: f64, diameter: f64) -> PyResult<Vec<usize>> {
    with_grid!(lengths, cell_size, diameter, |g| Ok(g.shape().to_vec()))
}

/// Cell-centre coordinates along each axis (one array per axis).
#[pyfunction]
#[pyo3(signature = (lengths, cell_size=1.0, diameter=1.0))]
fn cell_centres<'py>(
    py: Python<'py>,
    lengths: Vec<f64>,
    cell_size: f64,
    diameter: f64,
) -> PyResult<Vec<Bound<'py, PyArray1<f64>>>> {
    with_grid!(lengths, cell_size, diameter, |g| {
        let h = g.cell_size();
        Ok(g.shape()
            .iter()
            .map(|&n| {
                (0..n)
                    .map(|i| (i as f64 + 0.5) * h)
                    .collect::<Vec<f64>>()
                    .into_pyarray(py)
            })
            .collect())
    })
}

/// Validate cell values (the grid's shape, finite) and return the potential steps
/// across the positive face of every cell along each axis, each of the grid's shape.
fn steps<'py, const D: usize>(
    py: Python<'py>,
    values: &PyReadonlyArrayDyn<'py, f64>,
    grid: CellGrid<D>,
) -> PyResult<Vec<Bound<'py, PyArrayDyn<f64>>>> {
    let shape = grid.shape();
    let arr = values.as_array();
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "values has shape {:?}, the cell grid is {shape:?}",
            arr.shape()
        )));
    }
    let flat: Vec<f64> = arr.iter().copied().collect(); // iter() is C (row-major) order
    let pot = CellPotential::from_values(grid, flat).map_err(engine_err)?;
    let g = pot.grid();
    Ok((0..D)
        .map(|k| {
            let data = (0..g.n_cells())
                .map(|c| pot.step(g.unflat(c), Face::new(k, true)))
                .collect();
            ArrayD::from_shape_vec(IxDyn(&shape), data)
                .expect("one step per cell")
                .into_pyarray(py)
        })
        .collect())
}

/// Potential steps W(next cell along axis k) - W(cell), one array per axis.
#[pyfunction]
#[pyo3(signature = (values, lengths, cell_size=1.0, diameter=1.0))]
fn potential_steps<'py>(
    py: Python<'py>,
    values: PyReadonlyArrayDyn<'py, f64>,
    lengths: Vec<f64>,
    cell_size: f64,
    diameter: f64,
) -> PyResult<Vec<Bound<'py, PyArrayDyn<f64>>>> {
    with_grid!(lengths, cell_size, diameter, |g| steps(py, &values, g))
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

/// The engine in the dimension of its box.
#[derive(Clone)]
enum Engine {
    D2(Simulation<2>),
    D3(Simulation<3>),
}

/// Evaluate `$body` with `$s` bound to the simulation, whatever its dimension.
macro_rules! on {
    ($engine:expr, |$s:ident| $body:expr) => {
        match $engine {
            Engine::D2($s) => $body,
            Engine::D3($s) => $body,
        }
    };
}

/// An (n, D) array of per-particle vectors.
fn rows<'py, const D: usize>(py: Python<'py>, v: &[[f64; D]]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v.iter().flatten().copied().collect();
    Array2::from_shape_vec((v.len(), D), flat)
        .expect("D values per particle")
        .into_pyarray(py)
}

fn measured_dict<'py, const D: usize>(
    py: Python<'py>,
    sim: &Simulation<D>,
) -> PyResult<Bound<'py, PyDict>> {
    // the arrays are moved into numpy, not copied: a large box's measurements are
    // gigabytes, and reading them must not hold them twice
    let mut a = sim.measured();
    let d = PyDict::new(py);
    d.set_item("time", a.time)?;
    d.set_item("blocks", a.blocks)?;
    d.set_item("v2", a.v2)?;
    d.set_item("v4", a.v4)?;
    let momenta = ["px", "py", "pz"];
    let names: Vec<&str> = std::iter::once("count")
        .chain(momenta[..D].iter().copied())
        .chain(std::iter::once("kinetic"))
        .collect();
    for (q, name) in names.iter().enumerate() {
        d.set_item(*name, std::mem::take(a.quantity_mut(q)).into_pyarray(py))?;
        d.set_item(
            format!("block_sum_{name}"),
            std::mem::take(&mut a.block_sum[q]).into_pyarray(py),
        )?;
        d.set_item(
            format!("block_sq_{name}"),
            std::mem::take(&mut a.block_sq[q]).into_pyarray(py),
        )?;
    }
    // the collisional transfer along x per slab of cells (grainflow_md::Transfer)
    let transfer = sim.transfer();
    for (k, axis) in ["x", "y", "z"][..D].iter().enumerate() {
        d.set_item(
            format!("transfer_stress_{axis}"),
            transfer.stress[k].clone().into_pyarray(py),
        )?;
    }
    d.set_item("transfer_heat_x", transfer.heat.clone().into_pyarray(py))?;
    Ok(d)
}

/// The obstacle of (centre, radius, rule) arguments, or None.
fn obstacle_of<const D: usize>(
    centre: &Option<Vec<f64>>,
    radius: Option<f64>,
    rule: &str,
    temperature: f64,
) -> PyResult<Option<Obstacle<D>>> {
    let (Some(centre), Some(radius)) = (centre, radius) else {
        return Ok(None);
    };
    let centre: [f64; D] = centre.as_slice().try_into().map_err(|_| {
        PyValueError::new_err(format!(
            "obstacle_centre must hold {D} values, got {}",
            centre.len()
        ))
    })?;
    let rule = SurfaceRule::from_name(rule).map_err(engine_err)?;
    Ok(Some(Obstacle {
        centre,
        radius,
        rule,
        temperature,
    }))
}

/// The obstacle and its impulses as a dict (vectors as lists; torques with 3 components).
fn obstacle_dict<'py, const D: usize>(
    py: Python<'py>,
    held: &HeldObstacle<D>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (ob, imp) = (held.obstacle, held.impulse);
    d.set_item("centre", ob.centre.to_vec())?;
    d.set_item("radius", ob.radius)?;
    d.set_item("rule", ob.rule.name())?;
    d.set_item("temperature", ob.temperature)?;
    d.set_item("energy", imp.energy)?;
    d.set_item("contact_impulse", imp.contact.to_vec())?;
    d.set_item("potential_impulse", imp.potential.to_vec())?;
    d.set_item("contact_torque_impulse", imp.contact_torque.to_vec())?;
    d.set_item("potential_torque_impulse", imp.potential_torque.to_vec())?;
    d.set_item("hits", imp.hits)?;
    Ok(d)
}

/// A wall layer as a dict: radii, n_theta, radius, centre and its flat sums.
fn wall_layer_dict<'py, const D: usize>(
    py: Python<'py>,
    w: &WallLayer<D>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("centre", w.centre.to_vec())?;
    d.set_item("radius", w.radius)?;
    d.set_item("radii", w.radii.clone())?;
    d.set_item("n_theta", w.n_theta)?;
    d.set_item("wall", w.wall.clone().into_pyarray(py))?;
    d.set_item("reaction", w.reaction.clone().into_pyarray(py))?;
    d.set_item("kinetic_flux", w.kinetic_flux.clone().into_pyarray(py))?;
    d.set_item(
        "collisional_flux",
        w.collisional_flux.clone().into_pyarray(py),
    )?;
    d.set_item("moments", w.moments.clone().into_pyarray(py))?;
    Ok(d)
}

#[allow(clippy::too_many_arguments)]
fn random_engine<const D: usize>(
    values: &PyReadonlyArrayDyn<'_, f64>,
    grid: CellGrid<D>,
    params: Params,
    n: usize,
    t_init: f64,
    seed: u64,
    obstacle: Option<Obstacle<D>>,
) -> PyResult<Simulation<D>> {
    let shape = grid.shape();
    let arr = values.as_array();
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "potential values have shape {:?}, the cell grid is {shape:?}",
            arr.shape()
        )));
    }
    let flat: Vec<f64> = arr.iter().copied().collect();
    let pot = CellPotential::from_values(grid, flat).map_err(engine_err)?;
    Simulation::random_around(params, pot, n, t_init, seed, obstacle).map_err(engine_err)
}

/// The event-driven simulation (grainflow_md::Simulation) in 2D or 3D. Thin wrapper:
/// the Python class `grainflow.md.Simulation` validates inputs and builds outputs.
#[pyclass(module = "grainflow._core")]
struct MdEngine {
    engine: Engine,
}

#[pymethods]
impl MdEngine {
    #[new]
    #[pyo3(signature = (values, lengths, cell_size, alpha, delta, n, t_init, seed, mass=1.0, diameter=1.0, block=100.0,
                        obstacle_centre=None, obstacle_radius=None, obstacle_rule="bounce_back",
                        obstacle_temperature=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        values: PyReadonlyArrayDyn<'_, f64>,
        lengths: Vec<f64>,
        cell_size: f64,
        alpha: f64,
        delta: f64,
        n: usize,
        t_init: f64,
        seed: u64,
        mass: f64,
        diameter: f64,
        block: f64,
        obstacle_centre: Option<Vec<f64>>,
        obstacle_radius: Option<f64>,
        obstacle_rule: &str,
        obstacle_temperature: f64,
    ) -> PyResult<Self> {
        let params = Params {
            alpha,
            delta,
            mass,
            diameter,
            block,
        };
        let engine = match lengths.len() {
            2 => Engine::D2(random_engine(
                &values,
                grid_of::<2>(&lengths, cell_size, diameter)?,
                params,
                n,
                t_init,
                seed,
                obstacle_of::<2>(
                    &obstacle_centre,
                    obstacle_radius,
                    obstacle_rule,
                    obstacle_temperature,
                )?,
            )?),
            3 => Engine::D3(random_engine(
                &values,
                grid_of::<3>(&lengths, cell_size, diameter)?,
                params,
                n,
                t_init,
                seed,
                obstacle_of::<3>(
                    &obstacle_centre,
                    obstacle_radius,
                    obstacle_rule,
                    obstacle_temperature,
                )?,
            )?),
            d => {
                return Err(PyValueError::new_err(format!(
                    "lengths must hold 2 or 3 values (the dimension), got {d}"
                )))
            }
        };
        Ok(MdEngine { engine })
    }

    /// Restore from `to_bytes()`, in the dimension the bytes say.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        let engine = match checkpoint_dimension(data).map_err(engine_err)? {
            2 => Engine::D2(Simulation::from_bytes(data).map_err(engine_err)?),
            3 => Engine::D3(Simulation::from_bytes(data).map_err(engine_err)?),
            d => {
                return Err(engine_err(CheckpointError::Dimension {
                    found: d,
                    expected: 3,
                }))
            }
        };
        Ok(MdEngine { engine })
    }

    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &on!(&self.engine, |s| s.to_bytes()))
    }

    /// Advance by `duration`; the GIL is released while the engine runs and taken back
    /// every 2^16 events to let Python handle signals (Ctrl-C stops the run with
    /// KeyboardInterrupt, the state left consistent). An inelastic collapse stops it with
    /// the engine error kind "inelastic_collapse".
    fn run(&mut self, py: Python<'_>, duration: f64) -> PyResult<u64> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(PyValueError::new_err(format!(
                "duration must be positive, got {duration}"
            )));
        }
        let engine = &mut self.engine;
        let mut interrupt: Option<PyErr> = None;
        let (events, collapsed, time) = py.detach(|| {
            on!(engine, |s| {
                let events = s.run(duration, |_| {
                    Python::attach(|py| match py.check_signals() {
                        Ok(()) => false,
                        Err(e) => {
                            interrupt = Some(e);
                            true
                        }
                    })
                });
                (events, s.collapsed(), s.time())
            })
        });
        if let Some(e) = interrupt {
            return Err(e);
        }
        if collapsed {
            return Err(engine_err(MdError::Collapse { time }));
        }
        Ok(events)
    }

    #[getter]
    fn is_measuring(&self) -> bool {
        on!(&self.engine, |s| s.is_measuring())
    }

    #[getter]
    fn measured_time(&self) -> f64 {
        on!(&self.engine, |s| s.measured_time())
    }

    fn start_measuring(&mut self) {
        on!(&mut self.engine, |s| s.start_measuring())
    }

    fn measure_transfer(&mut self, on: bool) {
        on!(&mut self.engine, |s| s.measure_transfer(on))
    }

    /// Sum the wall layer (grainflow_md::WallLayer) around the obstacle from now on.
    fn measure_wall_layer(&mut self, radii: Vec<f64>, n_theta: usize) -> PyResult<()> {
        on!(&mut self.engine, |s| s
            .measure_wall_layer(&radii, n_theta)
            .map_err(engine_err))
    }

    fn stop_wall_layer(&mut self) {
        on!(&mut self.engine, |s| s.stop_wall_layer())
    }

    /// The wall layer's configuration and sums (flat arrays, `WallLayer`'s layout), or None.
    fn wall_layer<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        on!(&self.engine, |s| s
            .wall_layer()
            .map(|w| wall_layer_dict(py, &w))
            .transpose())
    }

    #[getter]
    fn dim(&self) -> usize {
        match self.engine {
            Engine::D2(_) => 2,
            Engine::D3(_) => 3,
        }
    }

    #[getter]
    fn time(&self) -> f64 {
        on!(&self.engine, |s| s.time())
    }

    #[getter]
    fn n(&self) -> usize {
        on!(&self.engine, |s| s.n())
    }

    /// Box lengths, cell size and the parameters the engine runs with.
    fn setup<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        on!(&self.engine, |s| {
            let g = s.potential().grid();
            d.set_item("lengths", g.lengths().to_vec())?;
            d.set_item("cell_size", g.cell_size())?;
            let p = s.params();
            d.set_item("alpha", p.alpha)?;
            d.set_item("delta", p.delta)?;
            d.set_item("mass", p.mass)?;
            d.set_item("diameter", p.diameter)?;
            d.set_item("block", p.block)?;
        });
        Ok(d)
    }

    /// The cell potential the engine runs with, in the grid's shape.
    fn cell_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        on!(&self.engine, |s| {
            let pot = s.potential();
            ArrayD::from_shape_vec(IxDyn(&pot.grid().shape()), pot.values().to_vec())
                .expect("one value per cell")
                .into_pyarray(py)
        })
    }

    fn counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let c = on!(&self.engine, |s| s.counts());
        d.set_item("collisions", c.collisions)?;
        d.set_item("crossings", c.crossings)?;
        d.set_item("reflections", c.reflections)?;
        d.set_item("stale", c.stale)?;
        Ok(d)
    }

    fn energies(&self) -> (f64, f64) {
        on!(&self.engine, |s| s.energies())
    }

    fn momentum(&self) -> Vec<f64> {
        on!(&self.engine, |s| s.momentum().to_vec())
    }

    /// The held obstacle and the impulses it has received since the start, or None.
    fn obstacle<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        on!(&self.engine, |s| s
            .obstacle()
            .map(|h| obstacle_dict(py, h))
            .transpose())
    }

    fn has_overlap(&self) -> bool {
        on!(&self.engine, |s| s.find_overlap().is_some())
    }

    /// (positions, velocities) at the current time, each of shape (n, D).
    fn state<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>) {
        on!(&self.engine, |s| (
            rows(py, &s.positions()),
            rows(py, &s.velocities())
        ))
    }

    /// Measurements up to now: dict of flat per-cell arrays and scalars.
    fn measured<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        on!(&self.engine, |s| measured_dict(py, s))
    }

    /// Heap bytes of the engine's state: cells, particles, cell_bytes, particle_bytes.
    fn memory<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = on!(&self.engine, |s| s.memory());
        let d = PyDict::new(py);
        d.set_item("cells", m.cells)?;
        d.set_item("particles", m.particles)?;
        d.set_item("cell_bytes", m.cell_bytes)?;
        d.set_item("particle_bytes", m.particle_bytes)?;
        Ok(d)
    }

    /// The measurements summed over the cells: time, blocks, v2, v4 and per quantity
    /// (count, px, py[, pz], kinetic) the summed integral, without per-cell arrays.
    fn measured_totals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (t, dim) = on!(&self.engine, |s| (
            s.measured_totals(),
            s.potential().grid().shape().len()
        ));
        let d = PyDict::new(py);
        d.set_item("time", t.time)?;
        d.set_item("blocks", t.blocks)?;
        d.set_item("v2", t.v2)?;
        d.set_item("v4", t.v4)?;
        let names = ["count", "px", "py", "pz"];
        for (q, value) in t.sums.iter().enumerate() {
            let name = if q == 0 {
                "count"
            } else if q <= dim {
                names[q]
            } else {
                "kinetic"
            };
            d.set_item(name, *value)?;
        }
        Ok(d)
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", grainflow_md::VERSION)?;
    let py = m.py();
    let engine_error = py.get_type::<EngineError>();
    let ns = PyDict::new(py);
    py.run(ENGINE_ERROR_STR, Some(&ns), None)?;
    engine_error.setattr(
        "__str__",
        ns.get_item("__str__")?
            .expect("ENGINE_ERROR_STR defines it"),
    )?;
    m.add("EngineError", engine_error)?;
    // the event loop's instruction set on this machine (same results either way)
    m.add("ENGINE_ISA", Isa::selected().name())?;
    m.add("ISA_VARIABLE", grainflow_md::ISA_VARIABLE)?;
    let names: Vec<&str> = Isa::ALL.iter().map(|i| i.name()).collect();
    m.add("ISA_NAMES", names)?;
    m.add_function(wrap_pyfunction!(cell_grid_shape, m)?)?;
    m.add_function(wrap_pyfunction!(cell_centres, m)?)?;
    m.add_function(wrap_pyfunction!(potential_steps, m)?)?;
    m.add_function(wrap_pyfunction!(cross_step, m)?)?;
    m.add_class::<MdEngine>()?;
    m.add("CHECKPOINT_FORMAT", grainflow_md::CHECKPOINT_FORMAT)?;
    m.add(
        "READABLE_CHECKPOINT_FORMATS",
        grainflow_md::READABLE_CHECKPOINT_FORMATS.to_vec(),
    )?;
    Ok(())
}
