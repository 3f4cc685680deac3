//! grainflow-md: the pure-Rust engine of grainflow.
//!
//! This crate holds no Python. It is the event-driven simulation of the driven
//! granular gas (Supplemental Material, section "Molecular Dynamics Simulations") in
//! two or three dimensions (`Simulation<D>`): the box is tiled by cubic cells, the
//! potential is constant inside each cell (its value at the cell centre), and a
//! particle whose centre reaches a cell face either crosses the potential step or is
//! reflected, conserving mechanical energy exactly.

// The modules are private: the crate's public surface is what the root re-exports.
mod checkpoint;
mod collision;
mod error;
mod event_tree;
mod grid;
mod isa;
mod measure;
mod memory;
mod obstacle;
mod params;
mod rng;
mod sim;
mod wall_layer;

pub use checkpoint::{checkpoint_dimension, CHECKPOINT_FORMAT, READABLE_CHECKPOINT_FORMATS};
pub use collision::{CollisionRule, DeltaRule, Elastic};
pub use error::{CheckpointError, EngineError, SetupError};
pub use grid::{barrier_crossing, CellGrid, CellPotential, Crossing, Face, GridError};
pub use isa::{Isa, ISA_VARIABLE};
pub use measure::{Accumulators, Counts, Transfer};
pub use obstacle::{HeldObstacle, Obstacle, ObstacleImpulse, SurfaceRule};
pub use params::Params;
pub use rng::Rng;
pub use sim::{MeasuredTotals, MemoryUse, Simulation, COLLAPSE_RATE, REBASE_INTERVAL};
pub use wall_layer::{
    WallLayer, COLLISIONAL_FLUX, KINETIC_FLUX, KINETIC_MOMENTS, MAX_SPHERES, MOMENTS, WALL,
};

/// Version of the engine (the Cargo package version).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
