//! Thin PyO3 bindings: `grainflow._core`. No physics lives here; every
//! function converts arguments, calls `grainflow_md`, and maps errors to
//! Python `ValueError`s that name the offending argument.

use grainflow_md::{barrier_crossing, CellGrid, CellPotential, Crossing, GridError};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn to_py_err(e: GridError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Shape (nx, ny) of the cell grid of a box lx x ly with cells of side cell_size.
#[pyfunction]
#[pyo3(signature = (lx, ly, cell_size=1.0, diameter=1.0))]
fn cell_grid_shape(lx: f64, ly: f64, cell_size: f64, diameter: f64) -> PyResult<(usize, usize)> {
    Ok(CellGrid::new(lx, ly, cell_size, diameter).map_err(to_py_err)?.shape())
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
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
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
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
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
        return Err(PyValueError::new_err(format!("mass must be positive, got {mass}")));
    }
    Ok(match barrier_crossing(vn, du, mass) {
        Crossing::Crossed { normal_velocity } => (true, normal_velocity),
        Crossing::Reflected { normal_velocity } => (false, normal_velocity),
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", grainflow_md::VERSION)?;
    m.add_function(wrap_pyfunction!(cell_grid_shape, m)?)?;
    m.add_function(wrap_pyfunction!(cell_centres, m)?)?;
    m.add_function(wrap_pyfunction!(potential_steps, m)?)?;
    m.add_function(wrap_pyfunction!(cross_step, m)?)?;
    Ok(())
}
