//! Event-driven molecular dynamics of inelastic hard disks (D = 2) or spheres (D = 3)
//! with Delta injection in a piecewise-constant cell potential (Supplemental Material,
//! "Molecular Dynamics Simulations"), periodic box.
//!
//! Algorithm.
//! * Cells of the potential double as the neighbour grid (side h >= sigma): a
//!   particle can only touch particles in the 3^D block of cells around its own.
//! * Local clocks: a particle is advanced only when it takes part in an event.
//! * One scheduled event per particle (its earliest: a cell-face crossing or a
//!   collision), kept in a complete binary tournament tree over the particles:
//!   rescheduling one updates its leaf and the log2(N) nodes above it, and
//!   the root is the next event; no stale entries accumulate. A collision is
//!   valid while the partner's trajectory counter `traj` is unchanged, else the
//!   particle is rescheduled when its turn comes.
//! * Crossings snap the particle onto the face and set the new cell explicitly
//!   (never recomputed from a rounded position), so no event is ever
//!   scheduled in the past; predicted times are clamped at "now".
//! * Time is measured from an epoch that is moved forward every
//!   `REBASE_INTERVAL` time units, keeping full precision over long runs.
//!
//! Collision rule: a `CollisionRule` type parameter (the Delta model by default, see
//! `collision`).
//!
//! Measurements are exact time integrals: between its events a particle stays in
//! one cell with a constant velocity, so its contribution to the per-cell
//! integrals of count, momentum and kinetic energy is added when it is advanced.
//!
//! Every sum over axes is folded from the first term, so the 2D engine does the very
//! floating-point operations of the former 2D-only engine: trajectories are unchanged
//! bit for bit.

mod cells;
mod events;
mod predict;
mod readout;
mod run;
mod setup;
#[cfg(test)]
mod tests;

use crate::collision::{CollisionRule, DeltaRule};
use crate::error::SetupError;
use crate::event_tree::EventTree;
pub(crate) use crate::event_tree::{FACE_BASE, NONE, OBSTACLE};
use crate::grid::{barrier_crossing, CellGrid, CellPotential, Crossing, Face};
use crate::measure::{
    add_segment, dot, segment_moments, Accumulators, CacheAligned, Counts, Transfer,
};
use crate::memory;
use crate::obstacle::{hit_time, moment, HeldObstacle, Obstacle, ObstacleImpulse};
pub use crate::params::Params;
use crate::rng::Rng;
use crate::wall_layer::WallLayer;
use std::mem::MaybeUninit;

/// Move the time origin forward every this many time units.
pub const REBASE_INTERVAL: f64 = 1024.0;

/// Box geometry cached for the hot loop.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Geometry<const D: usize> {
    pub(crate) lengths: [f64; D],
    pub(crate) h: f64,
    pub(crate) shape: [usize; D],
    pub(crate) strides: [usize; D],
}

impl<const D: usize> Geometry<D> {
    fn of(grid: &CellGrid<D>) -> Self {
        Geometry {
            lengths: grid.lengths(),
            h: grid.cell_size(),
            shape: grid.shape(),
            strides: grid.strides(),
        }
    }

    /// Minimum image of a separation (|d| < 1.5 L assumed, true for neighbouring cells).
    #[inline(always)]
    pub(crate) fn wrap(d: f64, l: f64) -> f64 {
        // selects, not branches: near a box edge the sign of d is a coin toss
        let wrapped = std::hint::select_unpredictable(d > 0.5 * l, d - l, d + l);
        std::hint::select_unpredictable(d > 0.5 * l || d < -0.5 * l, wrapped, d)
    }

    /// The separation from `a` of the start `b` of a straight flight with velocity v lasting
    /// dt, in the image of the flight's midpoint: the whole flight is then in one image, the
    /// nearest one wherever it comes within L/2 - |v| dt / 2 of `a` (a flight starting on
    /// the half-box plane would otherwise be followed in the far image).
    #[inline(always)]
    pub(crate) fn flight_separation(
        &self,
        a: &[f64; D],
        b: &[f64; D],
        v: &[f64; D],
        dt: f64,
    ) -> [f64; D] {
        let mid: [f64; D] = std::array::from_fn(|k| b[k] + 0.5 * v[k] * dt);
        let d = self.separation(a, &mid);
        std::array::from_fn(|k| d[k] - 0.5 * v[k] * dt)
    }

    /// Minimum-image vector b - a.
    #[inline(always)]
    pub(crate) fn separation(&self, a: &[f64; D], b: &[f64; D]) -> [f64; D] {
        std::array::from_fn(|k| Self::wrap(b[k] - a[k], self.lengths[k]))
    }
}

/// The hot record of one particle: position and velocity at its local clock `t`, the
/// clock of its accumulated measurements, its cell and the next member of that cell's
/// list and the potential there: what predicting a collision with it reads and what its
/// own crossing updates, in one record. Aligned to a cache line: in 2D it is exactly one
/// (64 bytes; unaligned, three records in four straddle two), in 3D two.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(align(64))]
pub(crate) struct Particle<const D: usize> {
    pub(crate) r: [f64; D],
    pub(crate) v: [f64; D],
    /// local clock (relative to the epoch)
    pub(crate) t: f64,
    /// time up to which this particle's contribution to the measurements is accumulated
    pub(crate) acc_t: f64,
    /// flat index of its cell
    pub(crate) cell: u32,
    /// next member of its cell's list (NONE at the end)
    pub(crate) next: u32,
    /// the potential of its cell (a crossing then reads only the new cell's: one
    /// random load fewer in a large box)
    pub(crate) w: f64,
}

/// The bookkeeping of one particle that only its own events read: cell coordinates
/// (kept with `cell`: no divisions in the hot loop), the previous list member, the
/// trajectory counter, and the scheduled event (collision partner, or a face code at
/// or above FACE_BASE, with the partner's trajectory counter when it was predicted; the
/// time is in the event tree). Aligned so that a record never straddles two cache lines.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(align(32))]
pub(crate) struct Book<const D: usize> {
    pub(crate) cidx: [u32; D],
    pub(crate) prev: u32,
    pub(crate) partner: u32,
    pub(crate) traj: u64,
    pub(crate) partner_traj: u64,
}

impl<const D: usize> Particle<D> {
    /// Position at `time` (not wrapped into the box).
    #[inline(always)]
    pub(crate) fn at(&self, time: f64) -> [f64; D] {
        let dt = time - self.t;
        std::array::from_fn(|k| self.r[k] + self.v[k] * dt)
    }
}

/// The simulation state in D dimensions with collision rule R. Fields are
/// crate-private: callers use the methods, and `to_bytes` / `from_bytes` checkpoint
/// and restore it exactly.
#[derive(Debug, Clone)]
pub struct Simulation<const D: usize = 2, R: CollisionRule = DeltaRule> {
    pub(crate) params: Params,
    pub(crate) potential: CellPotential<D>,
    pub(crate) n: usize,
    pub(crate) particles: Vec<Particle<D>>,
    pub(crate) book: Vec<Book<D>>,
    /// first member of each cell's list: intrusive doubly linked lists (4 bytes per cell,
    /// so the 3 x 3 neighbourhood of a dilute 2D gas costs three cache lines, not nine)
    pub(crate) head: Vec<u32>,
    pub(crate) events: EventTree,
    pub(crate) geo: Geometry<D>,
    /// per axis and cell coordinate c: the flat-index offsets of the cells c - 1, c, c + 1
    /// (periodic), so that a neighbourhood is sums of table entries, with no wrap tests
    pub(crate) neighbour_offsets: [Vec<[u32; 3]>; D],
    /// current time (relative to epoch) and the epoch
    pub(crate) now: f64,
    pub(crate) epoch: f64,
    pub(crate) counts: Counts,
    pub(crate) measuring: bool,
    pub(crate) acc: Accumulators<D>,
    /// the open block's per-cell integrals (count, D momenta, kinetic), interleaved
    /// (D + 2 per cell) so that one segment touches one cache line
    pub(crate) block_acc: CacheAligned,
    pub(crate) block_start: f64,
    pub(crate) rng: Rng,
    /// the collision rule, built from `params` (a type parameter: no dispatch in the hot loop)
    pub(crate) rule: R,
    /// set by `run` when it stopped on an inelastic collapse (not part of the state)
    pub(crate) collapsed: bool,
    /// the particle expected to have the next event (`EventTree::runner_up`), NONE if
    /// none: a prefetch target only (not part of the state)
    pub(crate) ahead: u32,
    /// a fixed obstacle (the held intruder) and the impulses it has received
    pub(crate) obstacle: Option<HeldObstacle<D>>,
    /// the collisional transfer along axis 0 per slab while measuring (`Transfer`), summed
    /// only when `transfer_on` (off by default: the collision loop pays one predictable branch)
    pub(crate) transfer: Transfer<D>,
    pub(crate) transfer_on: bool,
    /// the gas layer around the obstacle (`WallLayer`), summed while measuring when present
    pub(crate) wall_layer: Option<WallLayer<D>>,
}

/// The measurements summed over all cells (`Simulation::measured_totals`).
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredTotals {
    pub time: f64,
    pub blocks: u64,
    pub v2: f64,
    pub v4: f64,
    /// per quantity (count, momenta, kinetic energy): the time integral summed over cells
    pub sums: Vec<f64>,
}

/// Heap bytes of a simulation's state: the per-cell arrays (list heads, potential, open
/// block, totals, block squares) and the per-particle ones (hot record, bookkeeping,
/// event tree).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryUse {
    pub cells: usize,
    pub particles: usize,
    pub cell_bytes: usize,
    pub particle_bytes: usize,
}

impl MemoryUse {
    /// All of it.
    pub fn total(&self) -> usize {
        self.cell_bytes + self.particle_bytes
    }
}

/// Events per particle per unit time above which `run` stops and reports an inelastic
/// collapse: a driven gas at T ~ T_init makes a few to a few tens (collisions plus cell
/// crossings), and a collapsing cluster makes infinitely many in a finite time.
pub const COLLAPSE_RATE: f64 = 1e6;

impl<const D: usize, R: CollisionRule> Simulation<D, R> {
    pub(crate) fn grid(&self) -> &CellGrid<D> {
        self.potential.grid()
    }

    /// The fixed obstacle and the impulses it has received (None without one).
    pub fn obstacle(&self) -> Option<&HeldObstacle<D>> {
        self.obstacle.as_ref()
    }

    /// Whether the last `run` stopped on an inelastic collapse (COLLAPSE_RATE).
    pub fn collapsed(&self) -> bool {
        self.collapsed
    }

    /// Number of particles.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Event counts so far.
    pub fn counts(&self) -> Counts {
        self.counts
    }

    /// Model and numerical parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The cell potential.
    pub fn potential(&self) -> &CellPotential<D> {
        &self.potential
    }

    /// Whether the per-cell time integrals are running.
    pub fn is_measuring(&self) -> bool {
        self.measuring
    }

    /// Current absolute time.
    pub fn time(&self) -> f64 {
        self.epoch + self.now
    }
}
