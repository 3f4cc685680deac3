//! grainflow-md: the pure-Rust engine of grainflow.
//!
//! This crate holds no Python. It is the event-driven simulation of the driven
//! granular gas (Supplemental Material, section "Molecular Dynamics Simulations") in
//! two or three dimensions (`Simulation<D>`): the box is tiled by cubic cells, the
//! potential is constant inside each cell (its value at the cell centre), and a
//! particle whose centre reaches a cell face either crosses the potential step or is
//! reflected, conserving mechanical energy exactly.

pub mod checkpoint;
pub mod collision;
pub mod error;
pub(crate) mod event_tree;
pub mod grid;
pub mod isa;
pub mod measure;
pub(crate) mod memory;
pub mod obstacle;
pub mod params;
pub mod rng;
pub mod sim;

pub use checkpoint::{checkpoint_dimension, CHECKPOINT_FORMAT, READABLE_CHECKPOINT_FORMATS};
pub use collision::{CollisionRule, DeltaRule, Elastic};
pub use error::SetupError;
pub use grid::{barrier_crossing, CellGrid, CellPotential, Crossing, Face, GridError};
pub use isa::Isa;
pub use measure::{Accumulators, Counts};
pub use obstacle::{HeldObstacle, Obstacle, ObstacleImpulse, SurfaceRule};
pub use rng::Rng;
pub use params::Params;
pub use sim::{MeasuredTotals, MemoryUse, Simulation, COLLAPSE_RATE, REBASE_INTERVAL};

/// Version of the engine (the Cargo package version).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
