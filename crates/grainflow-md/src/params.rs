//! The model and numerical parameters of a simulation, and the checks every constructor
//! (and a restored checkpoint) applies to them and to an obstacle.

use crate::error::SetupError;
use crate::event_tree::NONE;
use crate::grid::CellGrid;
use crate::obstacle::Obstacle;

/// Model and numerical parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    pub alpha: f64,
    pub delta: f64,
    pub mass: f64,
    pub diameter: f64,
    /// Length of a measurement block (time); block averages give error bars.
    pub block: f64,
}

/// An obstacle must be finite, inside the box, and leave room around it: its diameter
/// plus a particle's below every box length (the minimum image must be unique).
pub(crate) fn check_obstacle<const D: usize>(
    ob: &Obstacle<D>,
    grid: &CellGrid<D>,
    diameter: f64,
) -> Result<(), SetupError> {
    let lengths = grid.lengths();
    if !(ob.radius.is_finite() && ob.radius > 0.0) {
        return Err(SetupError::bad(
            "obstacle",
            format!(
                "the obstacle's radius must be finite and positive, got {}",
                ob.radius
            ),
        ));
    }
    if let Some(k) = (0..D).find(|&k| !(ob.centre[k] >= 0.0 && ob.centre[k] < lengths[k])) {
        return Err(SetupError::bad(
            "obstacle",
            format!(
                "the obstacle's centre {:?} is outside the box along axis {k}",
                ob.centre
            ),
        ));
    }
    let diffuse = ob.rule == crate::obstacle::SurfaceRule::Diffuse;
    if !ob.temperature.is_finite() || ob.temperature < 0.0 || (diffuse && ob.temperature == 0.0) {
        return Err(SetupError::bad(
            "obstacle",
            format!(
                "the obstacle's wall temperature must be finite and {}, got {}",
                if diffuse {
                    "positive for the diffuse rule"
                } else {
                    ">= 0"
                },
                ob.temperature
            ),
        ));
    }
    let room = lengths.iter().copied().fold(f64::INFINITY, f64::min);
    if 2.0 * ob.radius + diameter >= room {
        return Err(SetupError::bad(
            "obstacle",
            format!(
                "an obstacle of radius {} does not fit a box of smallest side {room} (need 2 radius + diameter < side)",
                ob.radius
            ),
        ));
    }
    Ok(())
}

pub(crate) fn check_params<const D: usize>(
    p: &Params,
    grid: &CellGrid<D>,
) -> Result<(), SetupError> {
    if !(p.alpha > 0.0 && p.alpha <= 1.0) {
        return Err(SetupError::bad(
            "alpha",
            format!("alpha must lie in (0, 1], got {}", p.alpha),
        ));
    }
    if !(p.delta >= 0.0 && p.delta.is_finite()) {
        return Err(SetupError::bad(
            "delta",
            format!("delta must be >= 0, got {}", p.delta),
        ));
    }
    for (name, value) in [
        ("mass", p.mass),
        ("diameter", p.diameter),
        ("block", p.block),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(SetupError::bad(
                name,
                format!("{name} must be finite and positive, got {value}"),
            ));
        }
    }
    let shape = grid.shape();
    if shape.iter().any(|&c| c < 4) {
        return Err(SetupError::bad(
            "cell_size",
            format!("need at least 4 cells per axis, got {shape:?}"),
        ));
    }
    if grid.n_cells() >= NONE as usize {
        return Err(SetupError::bad(
            "cell_size",
            format!(
                "{} cells: at most {} (cell indices are 32-bit)",
                grid.n_cells(),
                NONE - 1
            ),
        ));
    }
    if grid.cell_size() < p.diameter * (1.0 - 1e-12) {
        return Err(SetupError::bad(
            "cell_size",
            "cell_size must be at least the particle diameter",
        ));
    }
    Ok(())
}
