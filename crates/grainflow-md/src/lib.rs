//! grainflow-md: the pure-Rust engine of grainflow.
//!
//! This crate holds no Python. It currently provides the cell-grid
//! discretisation of an external potential used by the event-driven
//! simulation (Supplemental Material, section "Molecular Dynamics
//! Simulations"): the box is tiled by square cells, the potential is constant
//! inside each cell (its value at the cell centre), and a disk whose centre
//! reaches a cell face either crosses the potential step or is reflected,
//! conserving mechanical energy exactly.

pub mod engine;
pub mod grid;

pub use engine::{Params, Rng, SetupError, Simulation};
pub use grid::{barrier_crossing, CellGrid, CellPotential, Crossing, Face, GridError};

/// Version of the engine (the Cargo package version).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
