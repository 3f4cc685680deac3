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

use crate::collision::{CollisionRule, DeltaRule};
use crate::error::SetupError;
use crate::event_tree::EventTree;
use crate::grid::{barrier_crossing, CellGrid, CellPotential, Crossing, Face};
use crate::measure::{add_segment, dot, segment_moments, Accumulators, CacheAligned, Counts};
use crate::memory;
use crate::obstacle::{hit_time, moment, HeldObstacle, Obstacle, ObstacleImpulse};
use crate::rng::Rng;
use std::mem::MaybeUninit;

/// Move the time origin forward every this many time units.
pub const REBASE_INTERVAL: f64 = 1024.0;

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
    /// An empty shell with the right sizes (no placement, no scheduling), for
    /// `with_state` and `from_bytes`.
    pub(crate) fn empty(params: Params, potential: CellPotential<D>, n: usize) -> Self {
        let grid = potential.grid().clone();
        let cells = grid.n_cells();
        Simulation {
            n,
            particles: memory::filled(
                n,
                Particle {
                    r: [0.0; D],
                    v: [0.0; D],
                    t: 0.0,
                    acc_t: 0.0,
                    cell: 0,
                    next: NONE,
                    w: 0.0,
                },
            ),
            book: memory::filled(
                n,
                Book {
                    cidx: [0; D],
                    prev: NONE,
                    partner: u32::MAX,
                    traj: 0,
                    partner_traj: 0,
                },
            ),
            head: memory::filled(cells, NONE),
            events: EventTree::new(n),
            geo: Geometry::of(&grid),
            neighbour_offsets: neighbour_offsets(&grid),
            now: 0.0,
            epoch: 0.0,
            counts: Counts::default(),
            measuring: false,
            acc: Accumulators::new(cells),
            block_acc: CacheAligned::zeros(cells * Accumulators::<D>::QUANTITIES),
            block_start: 0.0,
            rng: Rng::new(0),
            rule: R::from_params(&params),
            collapsed: false,
            ahead: NONE,
            obstacle: None,
            params,
            potential,
        }
    }

    /// A simulation with given positions and velocities (positions must not overlap).
    pub fn with_state(
        params: Params,
        potential: CellPotential<D>,
        positions: Vec<[f64; D]>,
        velocities: Vec<[f64; D]>,
        rng: Rng,
    ) -> Result<Self, SetupError> {
        Self::with_state_around(params, potential, positions, velocities, rng, None)
    }

    /// `with_state` with an optional fixed obstacle (no particle may overlap it).
    pub fn with_state_around(
        params: Params,
        potential: CellPotential<D>,
        positions: Vec<[f64; D]>,
        velocities: Vec<[f64; D]>,
        rng: Rng,
        obstacle: Option<Obstacle<D>>,
    ) -> Result<Self, SetupError> {
        check_params(&params, potential.grid())?;
        if let Some(ob) = &obstacle {
            check_obstacle(ob, potential.grid(), params.diameter)?;
        }
        let n = positions.len();
        if velocities.len() != n {
            return Err(SetupError::bad(
                "positions",
                "positions and velocities must have equal lengths",
            ));
        }
        if let Some(bad) = positions
            .iter()
            .chain(velocities.iter())
            .find(|p| p.iter().any(|c| !c.is_finite()))
        {
            return Err(SetupError::bad(
                "positions",
                format!("positions and velocities must be finite, got {bad:?}"),
            ));
        }
        let grid = potential.grid().clone();
        let lengths = grid.lengths();
        let mut sim = Simulation::empty(params, potential, n);
        for (p, (r, v)) in sim
            .particles
            .iter_mut()
            .zip(positions.iter().zip(velocities))
        {
            p.r = std::array::from_fn(|k| r[k].rem_euclid(lengths[k]));
            p.v = v;
        }
        sim.rng = rng;
        for i in 0..n {
            let c = grid.flat(grid.cell_of(sim.particles[i].r));
            sim.insert(i, c);
        }
        if let Some((i, j)) = sim.find_overlap() {
            return Err(SetupError::Overlap { i, j });
        }
        if let Some(ob) = obstacle {
            let g = sim.geo;
            if let Some(i) = (0..n).find(|&i| {
                let d = g.separation(&ob.centre, &sim.particles[i].r);
                dot(&d, &d) < ob.radius * ob.radius * (1.0 - 1e-9)
            }) {
                return Err(SetupError::bad(
                    "positions",
                    format!("particle {i} lies inside the obstacle"),
                ));
            }
            sim.obstacle = Some(HeldObstacle {
                obstacle: ob,
                impulse: ObstacleImpulse::default(),
            });
        }
        for i in 0..n {
            sim.schedule(i);
        }
        Ok(sim)
    }

    /// The paper's initial state: uniform random non-overlapping positions, Gaussian
    /// velocities at temperature `t_init`, total momentum set to zero (in 2D also the
    /// angular momentum about the box centre, as in the paper's protocol), then
    /// rescaled to exactly `t_init`.
    pub fn random(
        params: Params,
        potential: CellPotential<D>,
        n: usize,
        t_init: f64,
        seed: u64,
    ) -> Result<Self, SetupError> {
        Self::random_around(params, potential, n, t_init, seed, None)
    }

    /// `random` with an optional fixed obstacle: positions are drawn outside it (the
    /// draws are those of `random`, with the ones inside the obstacle rejected).
    pub fn random_around(
        params: Params,
        potential: CellPotential<D>,
        n: usize,
        t_init: f64,
        seed: u64,
        obstacle: Option<Obstacle<D>>,
    ) -> Result<Self, SetupError> {
        check_params(&params, potential.grid())?;
        if let Some(ob) = &obstacle {
            check_obstacle(ob, potential.grid(), params.diameter)?;
        }
        if !(t_init.is_finite() && t_init > 0.0) {
            return Err(SetupError::bad(
                "t_init",
                format!("t_init must be positive, got {t_init}"),
            ));
        }
        let mut rng = Rng::new(seed);
        let lengths = potential.grid().lengths();
        let excluded = obstacle.map(|ob| (ob.centre, ob.radius));
        let positions = random_positions(&mut rng, lengths, params.diameter, n, excluded)?;
        let sd = (t_init / params.mass).sqrt();
        let mut v = vec![[0.0; D]; n];
        // axis by axis (all vx, then all vy, ...): the 2D engine's draw order
        for k in 0..D {
            for vi in v.iter_mut() {
                vi[k] = rng.normal() * sd;
            }
        }
        if n > 1 {
            remove_mean(&mut v);
            if D == 2 {
                // angular momentum about the box centre (positions in [0, L))
                let (cx, cy) = (lengths[0] / 2.0, lengths[1] / 2.0);
                let (mut lz, mut inertia) = (0.0, 0.0);
                for (r, vi) in positions.iter().zip(&v) {
                    let (rx, ry) = (r[0] - cx, r[1] - cy);
                    lz += rx * vi[1] - ry * vi[0];
                    inertia += rx * rx + ry * ry;
                }
                let omega = if inertia > 0.0 { lz / inertia } else { 0.0 };
                for (r, vi) in positions.iter().zip(v.iter_mut()) {
                    let (rx, ry) = (r[0] - cx, r[1] - cy);
                    vi[0] += omega * ry;
                    vi[1] -= omega * rx;
                }
                // the rotation removal keeps the total momentum only approximately: remove it again
                remove_mean(&mut v);
            }
            let ke: f64 = v.iter().map(|vi| dot(vi, vi)).sum::<f64>() * params.mass / 2.0;
            let target = t_init * n as f64 * D as f64 / 2.0; // D/2 N T
            if ke > 0.0 {
                let f = (target / ke).sqrt();
                for vi in v.iter_mut() {
                    for c in vi.iter_mut() {
                        *c *= f;
                    }
                }
            }
        }
        Simulation::with_state_around(params, potential, positions, v, rng, obstacle)
    }

    pub(crate) fn grid(&self) -> &CellGrid<D> {
        self.potential.grid()
    }

    /// Any overlapping pair (debug check), by cell neighbourhoods.
    pub fn find_overlap(&self) -> Option<(usize, usize)> {
        let s2 = self.params.diameter * self.params.diameter;
        for i in 0..self.n {
            let ri = self.particles[i].at(self.now);
            for j in self.neighbours(i) {
                if j <= i {
                    continue;
                }
                let d = self.geo.separation(&ri, &self.particles[j].at(self.now));
                if dot(&d, &d) < s2 * (1.0 - 1e-9) {
                    return Some((i, j));
                }
            }
        }
        None
    }

    /// Calls `visit` with each of the 3^D cells around particle i's cell (periodic),
    /// axis 0 outermost, each offset in the order c - 1, c, c + 1. The loops are written
    /// out per dimension (D is a constant: the other branch is compiled away), so that
    /// no block of cell indices is materialised.
    #[inline(always)]
    pub(crate) fn for_each_neighbour_cell(&self, i: usize, mut visit: impl FnMut(usize)) {
        let index = self.book[i].cidx;
        let table = &self.neighbour_offsets;
        let first = &table[0][index[0] as usize];
        let last = &table[D - 1][index[D - 1] as usize];
        for &a in first {
            if D == 2 {
                for &b in last {
                    visit((a + b) as usize);
                }
            } else {
                for &b in &table[1][index[1] as usize] {
                    for &c in last {
                        visit((a + b + c) as usize);
                    }
                }
            }
        }
    }

    /// The list heads of the 3^D cells around particle i's cell, in the order of
    /// `for_each_neighbour_cell`, into `heads`, and the bit mask of the non-empty ones.
    /// Away from the box faces along the last (contiguous) axis, the three cells
    /// y - 1, y, y + 1 of each column of the block are adjacent in memory: one 16-byte
    /// load and one compare give their heads and occupancy (x86_64; elsewhere, and at
    /// the faces, one cell at a time). Every slot below 3^D is written (the array need
    /// not be initialised: 28 stores a call saved).
    #[inline(always)]
    pub(crate) fn gather_heads(&self, i: usize, heads: &mut [MaybeUninit<u32>; 28]) -> u32 {
        let index = self.book[i].cidx;
        let y = index[D - 1] as usize;
        let head = &self.head[..];
        #[cfg(target_arch = "x86_64")]
        if y >= 1 && y + 3 <= self.geo.shape[D - 1] {
            use std::arch::x86_64::*;
            let table = &self.neighbour_offsets;
            let first = &table[0][index[0] as usize];
            let mut occupied = 0u32;
            let mut slot = 0;
            // SAFETY: each column base is a flat cell index with last coordinate 0, so
            // base + y - 1 .. base + y + 2 are the cells (column, y - 1 ..= y + 2) with
            // y + 2 < shape[D - 1]: inside the column, below head.len(). The store writes
            // heads[slot .. slot + 4] with slot <= 3 (2D: 6, 3D: 24) + 3 < 28. SSE2 is
            // part of x86_64.
            unsafe {
                let none = _mm_set1_epi32(-1);
                let mut column = |base: usize, heads: &mut [MaybeUninit<u32>; 28]| {
                    debug_assert!(base + y + 2 < head.len() && slot + 4 <= heads.len());
                    let v = _mm_loadu_si128(head.as_ptr().add(base + y - 1).cast());
                    _mm_storeu_si128(heads.as_mut_ptr().add(slot).cast(), v);
                    let empty = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(v, none)));
                    occupied |= ((!empty as u32) & 7) << slot;
                    slot += 3;
                };
                for &a in first {
                    if D == 2 {
                        column(a as usize, heads);
                    } else {
                        for &b in &table[1][index[1] as usize] {
                            column((a + b) as usize, heads);
                        }
                    }
                }
            }
            return occupied;
        }
        let mut occupied = 0u32;
        let mut len = 0;
        self.for_each_neighbour_cell(i, |c| {
            debug_assert!(c < head.len());
            // SAFETY: c is a sum of `neighbour_offsets` entries, one per axis, each below
            // shape[k] * strides[k]: a flat cell index, below n_cells = head.len()
            let first = unsafe { *head.get_unchecked(c) };
            heads[len].write(first);
            occupied |= ((first != NONE) as u32) << len;
            len += 1;
        });
        occupied
    }

    pub(crate) fn neighbours(&self, i: usize) -> Vec<usize> {
        let mut out = Vec::new();
        self.for_each_neighbour_cell(i, |c| {
            let mut j = self.head[c];
            while j != NONE {
                if j as usize != i {
                    out.push(j as usize);
                }
                j = self.particles[j as usize].next;
            }
        });
        out
    }

    #[inline]
    pub(crate) fn insert(&mut self, i: usize, c: usize) {
        let index = self.grid().unflat(c).map(|v| v as u32);
        self.insert_at(i, c, index);
    }

    #[inline(always)]
    pub(crate) fn insert_at(&mut self, i: usize, c: usize, index: [u32; D]) {
        let h = self.head[c];
        self.particles[i].next = h;
        self.book[i].prev = NONE;
        if h != NONE {
            self.book[h as usize].prev = i as u32;
        }
        self.head[c] = i as u32;
        self.particles[i].cell = c as u32;
        self.particles[i].w = self.potential.values()[c];
        self.book[i].cidx = index;
    }

    #[inline(always)]
    pub(crate) fn remove(&mut self, i: usize) {
        let (p, n) = (self.book[i].prev, self.particles[i].next);
        if p != NONE {
            self.particles[p as usize].next = n;
        } else {
            self.head[self.particles[i].cell as usize] = n;
        }
        if n != NONE {
            self.book[n as usize].prev = p;
        }
    }

    /// Local coordinates of particle i (at `ri`, time `now`) inside its own cell.
    #[inline(always)]
    pub(crate) fn local(&self, i: usize, ri: &[f64; D]) -> [f64; D] {
        let g = &self.geo;
        // The cell index is authoritative; a position may sit one box length below it (a
        // crossing of the face at 0 leaves r = 0 in the last cell), never above it: so the
        // one-sided wrap, the same values as `Geometry::wrap` in fewer instructions.
        std::array::from_fn(|k| {
            let d = ri[k] - self.book[i].cidx[k] as f64 * g.h;
            debug_assert!(d <= 0.5 * g.lengths[k], "a position above its cell");
            std::hint::select_unpredictable(d < -0.5 * g.lengths[k], d + g.lengths[k], d)
        })
    }

    /// Earliest event of particle i from `now`, set in the event tree.
    #[inline(always)]
    pub(crate) fn schedule(&mut self, i: usize) {
        let now = self.now;
        let me = self.particles[i];
        let ri = me.at(now);
        let g = self.geo;
        let h = g.h;
        let u = self.local(i, &ri);
        let vi = me.v;
        // which face comes first is a coin toss: select, do not branch (ties to the lower axis)
        let mut t_face = face_time(u[0], vi[0], h);
        let mut face = std::hint::select_unpredictable(vi[0] > 0.0, 0, 1);
        for k in 1..D {
            let tk = face_time(u[k], vi[k], h);
            let first = tk < t_face;
            t_face = std::hint::select_unpredictable(first, tk, t_face);
            let code = 2 * k as u32 + std::hint::select_unpredictable(vi[k] > 0.0, 0, 1);
            face = std::hint::select_unpredictable(first, code, face);
        }
        let mut best_time = now + t_face.max(0.0);
        let mut best_partner = FACE_BASE + face;
        let mut best_traj = 0;
        let s2 = self.params.diameter * self.params.diameter;
        // slices of one common length n: one bounds check per partner, not one per array
        let n = self.n;
        let (particles, book) = (&self.particles[..n], &self.book[..n]);
        // Most cells of a dilute gas are empty, and whether one is occupied is a coin toss:
        // gather the 3^D list heads and a bit mask of the occupied ones without branching,
        // then visit only those (in block order). The own cell counts only if it holds
        // another particle.
        let mut heads = [MaybeUninit::<u32>::uninit(); 28];
        let mut occupied = self.gather_heads(i, &mut heads);
        let centre = if D == 2 { 4 } else { 13 };
        // SAFETY: `gather_heads` wrote slots 0 .. 3^D, the centre and every occupied one
        let head = |slot: usize| unsafe { heads[slot].assume_init() };
        let alone = head(centre) == i as u32 && me.next == NONE;
        occupied &= !((alone as u32) << centre);
        while occupied != 0 {
            let slot = occupied.trailing_zeros() as usize;
            occupied &= occupied - 1;
            let mut next = head(slot);
            while next != NONE {
                let j = next as usize;
                next = particles[j].next;
                if j == i {
                    continue; // itself: skipped before any arithmetic
                }
                let pj = &particles[j];
                let dtj = now - pj.t;
                let d: [f64; D] = std::array::from_fn(|k| {
                    Geometry::<D>::wrap(pj.r[k] + pj.v[k] * dtj - ri[k], g.lengths[k])
                });
                let dv: [f64; D] = std::array::from_fn(|k| pj.v[k] - vi[k]);
                let b = dot(&d, &dv);
                if b >= 0.0 {
                    continue; // receding
                }
                let v2 = dot(&dv, &dv);
                let c2 = dot(&d, &d) - s2;
                let disc = b * b - v2 * c2;
                if disc < 0.0 {
                    continue;
                }
                // stable root; an approaching pair already (numerically) in contact collides now
                let dt = if c2 <= 0.0 {
                    0.0
                } else {
                    c2 / (-b + disc.sqrt())
                };
                if now + dt < best_time {
                    best_time = now + dt;
                    best_partner = j as u32;
                    best_traj = book[j].traj;
                }
            }
        }
        if let Some(held) = &self.obstacle {
            let ob = held.obstacle;
            let d: [f64; D] =
                std::array::from_fn(|k| Geometry::<D>::wrap(ri[k] - ob.centre[k], g.lengths[k]));
            if let Some(dt) = hit_time(&d, &vi, ob.radius) {
                if now + dt < best_time {
                    best_time = now + dt;
                    best_partner = OBSTACLE;
                    best_traj = 0;
                }
            }
        }
        self.book[i].partner = best_partner;
        self.book[i].partner_traj = best_traj;
        self.events.set(i, best_time);
    }

    /// Particle i reaches the obstacle's surface: bounce by its rule, and record the
    /// impulse m (v - v') and its torque about the centre.
    #[inline(always)]
    pub(crate) fn obstacle_hit(&mut self, i: usize) {
        let now = self.now;
        self.advance(i, now);
        let geo = self.geo;
        let m = self.params.mass;
        let p = self.particles[i];
        if let Some(held) = self.obstacle.as_mut() {
            let ob = held.obstacle;
            let d = geo.separation(&ob.centre, &p.r);
            let r = dot(&d, &d).sqrt();
            let normal: [f64; D] = std::array::from_fn(|k| d[k] / r);
            if dot(&p.v, &normal) < 0.0 {
                let after = ob.rule.bounce(&p.v, &normal);
                let j: [f64; D] = std::array::from_fn(|k| m * (p.v[k] - after[k]));
                let torque = moment(&d, &j);
                let rec = &mut held.impulse;
                for (a, b) in rec.contact.iter_mut().zip(j) {
                    *a += b;
                }
                for (a, b) in rec.contact_torque.iter_mut().zip(torque) {
                    *a += b;
                }
                rec.hits += 1;
                self.particles[i].v = after;
            }
        }
        self.book[i].traj += 1;
        self.schedule(i);
    }

    /// The reaction on the obstacle (which sources the potential) of the impulse m dv
    /// along axis k that a potential step gave particle i, now at its face.
    #[inline]
    fn potential_reaction(&mut self, i: usize, k: usize, dv: f64) {
        let geo = self.geo;
        let m = self.params.mass;
        let r = self.particles[i].r;
        if let Some(held) = self.obstacle.as_mut() {
            let d = geo.separation(&held.obstacle.centre, &r);
            let mut j = [0.0; D];
            j[k] = -m * dv;
            let torque = moment(&d, &j);
            let rec = &mut held.impulse;
            rec.potential[k] += j[k];
            for (a, b) in rec.potential_torque.iter_mut().zip(torque) {
                *a += b;
            }
        }
    }

    /// Add particle i's time integrals (constant velocity, one cell) up to `time`.
    #[inline(always)]
    pub(crate) fn accumulate(&mut self, i: usize, time: f64) {
        if self.measuring {
            let dt = time - self.particles[i].acc_t;
            if dt > 0.0 {
                let (a2, a4) = add_segment(
                    &mut self.block_acc,
                    self.particles[i].cell as usize,
                    &self.particles[i].v,
                    dt,
                    self.params.mass,
                );
                self.acc.v2 += a2;
                self.acc.v4 += a4;
            }
        }
        self.particles[i].acc_t = time;
    }

    /// Move particle i to `time` (after accumulating its integrals up to then).
    #[inline(always)]
    pub(crate) fn advance(&mut self, i: usize, time: f64) {
        self.accumulate(i, time);
        let p = &mut self.particles[i];
        let dt = time - p.t;
        if dt > 0.0 {
            for k in 0..D {
                p.r[k] += p.v[k] * dt;
            }
        }
        p.t = time;
    }

    /// Particle i reaches `face` of its cell, as decided when the event was scheduled:
    /// cross the potential step or reflect.
    /// The cell particle i enters through `face`: (its coordinate along the face's axis,
    /// its flat index), from i's cell `here`.
    #[inline(always)]
    fn across(&self, i: usize, face: Face, here: usize) -> (usize, usize) {
        let g = &self.geo;
        let k = face.axis();
        let (c, n) = (self.book[i].cidx[k] as usize, g.shape[k]);
        // which face is a coin toss: select the neighbour, do not branch (the wraps at the
        // box edges are rare, so their branches predict well)
        let up = if c + 1 == n { 0 } else { c + 1 };
        let down = if c == 0 { n - 1 } else { c - 1 };
        let nc = std::hint::select_unpredictable(face.is_positive(), up, down);
        (nc, here - c * g.strides[k] + nc * g.strides[k])
    }

    /// Prefetch for the expected next event (`ahead`), whose records were asked for at
    /// this event's start and have arrived by its middle: what its crossing will touch,
    /// or its collision partner's records.
    #[inline(always)]
    fn prefetch_ahead(&self) {
        let r = self.ahead as usize;
        if self.ahead == NONE || r >= self.n {
            return;
        }
        let code = self.book[r].partner;
        if code >= FACE_BASE {
            if code != OBSTACLE {
                let face = Face::from_code(code - FACE_BASE);
                let here = self.particles[r].cell as usize;
                let (nc, next) = self.across(r, face, here);
                self.prefetch_crossing(r, here, next, face.axis(), nc);
            }
        } else {
            crate::event_tree::prefetch_record(self.particles.as_ptr().wrapping_add(code as usize));
            crate::event_tree::prefetch_record(self.book.as_ptr().wrapping_add(code as usize));
        }
    }

    #[inline(always)]
    pub(crate) fn crossing(&mut self, i: usize, face: Face) {
        let now = self.now;
        let g = self.geo;
        let k = face.axis();
        let (c, l) = (self.book[i].cidx[k] as usize, g.lengths[k]);
        let positive = face.is_positive();
        let face_pos = (c + positive as usize) as f64 * g.h;
        let here = self.particles[i].cell as usize;
        let (nc, next) = self.across(i, face, here);
        let prefetching = self.prefetching();
        if prefetching {
            self.prefetch_crossing(i, here, next, k, nc);
        }
        self.advance(i, now);
        let vn = self.particles[i].v[k];
        let du = self.potential.values()[next] - self.particles[i].w;
        match barrier_crossing(vn, du, self.params.mass) {
            Crossing::Crossed { normal_velocity } => {
                // onto the face, wrapped into the box (the new cell index is set explicitly)
                let p = &mut self.particles[i];
                p.r[k] = if face_pos >= l {
                    face_pos - l
                } else {
                    face_pos
                };
                p.v[k] = normal_velocity;
                let mut index = self.book[i].cidx;
                index[k] = nc as u32;
                self.remove(i);
                self.insert_at(i, next, index);
                self.counts.crossings += 1;
                if du != 0.0 {
                    self.book[i].traj += 1;
                    if self.obstacle.is_some() {
                        self.potential_reaction(i, k, normal_velocity - vn);
                    }
                }
            }
            Crossing::Reflected { normal_velocity } => {
                // stay in the cell, on its own face (not wrapped)
                let p = &mut self.particles[i];
                p.r[k] = face_pos;
                p.v[k] = normal_velocity;
                self.counts.reflections += 1;
                self.book[i].traj += 1;
                if self.obstacle.is_some() {
                    self.potential_reaction(i, k, normal_velocity - vn);
                }
            }
        }
        if prefetching {
            self.prefetch_ahead();
        }
        self.schedule(i);
    }

    /// Start loading, all at once, the lines a crossing of particle i from cell `here`
    /// into `next` (coordinate `nc` along axis k) will touch at random places in a large
    /// box: the open-block record of `here`, the potential and list head of `next`, and
    /// the list heads of the new neighbourhood (one line per column of the block).
    /// Without the hints these misses come one after another (each load is reached only
    /// when the one before has retired); nothing here changes what is computed.
    #[inline(always)]
    fn prefetch_crossing(&self, i: usize, here: usize, next: usize, k: usize, nc: usize) {
        use crate::event_tree::prefetch;
        if self.measuring {
            prefetch(
                self.block_acc
                    .as_ptr()
                    .wrapping_add(here * Accumulators::<D>::QUANTITIES),
            );
        }
        prefetch(self.potential.values().as_ptr().wrapping_add(next));
        let head = self.head.as_ptr();
        prefetch(head.wrapping_add(next));
        let mut index = self.book[i].cidx;
        index[k] = nc as u32;
        let table = &self.neighbour_offsets;
        let low = table[D - 1][index[D - 1] as usize][0] as usize; // the column's first cell
        for &a in &table[0][index[0] as usize] {
            if D == 2 {
                prefetch(head.wrapping_add(a as usize + low));
            } else {
                for &b in &table[1][index[1] as usize] {
                    prefetch(head.wrapping_add((a + b) as usize + low));
                }
            }
        }
    }

    #[inline(always)]
    pub(crate) fn collision(&mut self, i: usize, j: usize) {
        let now = self.now;
        self.advance(i, now);
        self.advance(j, now);
        let (pi, pj) = (self.particles[i], self.particles[j]);
        let d = self.geo.separation(&pi.r, &pj.at(now));
        let r = dot(&d, &d).sqrt();
        let s: [f64; D] = std::array::from_fn(|k| d[k] / r);
        let g: [f64; D] = std::array::from_fn(|k| pi.v[k] - pj.v[k]);
        let gn = dot(&g, &s);
        if gn > 0.0 {
            let b = self.rule.normal_change(gn);
            for (k, sk) in s.iter().enumerate() {
                self.particles[i].v[k] -= b * sk;
                self.particles[j].v[k] += b * sk;
            }
            self.counts.collisions += 1;
        }
        self.book[i].traj += 1;
        self.book[j].traj += 1;
        self.schedule(i);
        self.schedule(j);
    }

    pub(crate) fn rebase(&mut self) {
        let now = self.now;
        for i in 0..self.n {
            self.advance(i, now);
            self.particles[i].t = 0.0;
            self.particles[i].acc_t = 0.0;
        }
        // a common shift keeps the order of the scheduled events: no rebuild needed
        self.events.shift(now);
        self.block_start -= now;
        self.epoch += now;
        self.now = 0.0;
    }

    pub(crate) fn flush_block(&mut self) {
        let now = self.now;
        for i in 0..self.n {
            self.accumulate(i, now); // measurements only: the dynamics is not touched
        }
        let span = now - self.block_start;
        if span > 0.0 {
            self.acc.close_block(&self.block_acc, span);
            self.block_acc.iter_mut().for_each(|v| *v = 0.0);
        }
        self.block_start = now;
    }

    /// The fixed obstacle and the impulses it has received (None without one).
    pub fn obstacle(&self) -> Option<&HeldObstacle<D>> {
        self.obstacle.as_ref()
    }

    /// Whether the last `run` stopped on an inelastic collapse (COLLAPSE_RATE).
    pub fn collapsed(&self) -> bool {
        self.collapsed
    }

    /// The time measured so far (completed blocks plus the open one; 0 before measuring).
    pub fn measured_time(&self) -> f64 {
        if self.measuring {
            self.acc.time + (self.now - self.block_start)
        } else {
            self.acc.time
        }
    }

    /// The heap memory of the state, by what it scales with (the checkpointed state; the
    /// copies `measured` returns are the caller's).
    pub fn memory(&self) -> MemoryUse {
        let cells = self.head.len();
        let per_cell = self.head.capacity() * std::mem::size_of::<u32>()
            + std::mem::size_of_val(self.potential.values())
            + self.block_acc.bytes()
            + self.acc.bytes();
        let per_particle = self.particles.capacity() * std::mem::size_of::<Particle<D>>()
            + self.book.capacity() * std::mem::size_of::<Book<D>>()
            + self.events.bytes();
        MemoryUse {
            cells,
            particles: self.n,
            cell_bytes: per_cell,
            particle_bytes: per_particle,
        }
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

    /// Velocities of every particle (constant between its events).
    pub fn velocities(&self) -> Vec<[f64; D]> {
        self.particles.iter().map(|p| p.v).collect()
    }

    /// Whether the per-cell time integrals are running.
    pub fn is_measuring(&self) -> bool {
        self.measuring
    }

    /// Start accumulating measurements from now.
    pub fn start_measuring(&mut self) {
        let now = self.now;
        self.particles.iter_mut().for_each(|p| p.acc_t = now);
        self.measuring = true;
        self.block_start = now;
    }

    /// Current absolute time.
    pub fn time(&self) -> f64 {
        self.epoch + self.now
    }

    /// Run for `duration` time units (absolute end time epoch + now + duration).
    /// Returns the number of events processed. `stop` is polled every 2^16 events (a
    /// caller's interrupt); the run also stops, with `collapsed()` true, when those 2^16
    /// events took less time than COLLAPSE_RATE allows (an inelastic collapse).
    /// The loop runs with the instruction set `isa::selected()` found (same results).
    pub fn run(&mut self, duration: f64, stop: impl FnMut(u64) -> bool) -> u64 {
        self.run_with(crate::isa::selected(), duration, stop)
    }

    /// `run` with the loop of a given instruction set: X86V3 only where the CPU has it
    /// (`isa::selected()` says), otherwise the baseline loop.
    pub(crate) fn run_with(
        &mut self,
        isa: crate::isa::Isa,
        duration: f64,
        stop: impl FnMut(u64) -> bool,
    ) -> u64 {
        #[cfg(target_arch = "x86_64")]
        if isa == crate::isa::Isa::X86V3 && crate::isa::available(isa) {
            // SAFETY: the CPU has every feature `run_v3` is compiled for
            return unsafe { self.run_v3(duration, stop) };
        }
        let _ = isa;
        self.run_events(duration, stop)
    }

    /// The event loop compiled for x86-64-v3 without FMA (`isa`): the same operations
    /// in the same order, so the same trajectories bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,movbe,popcnt,sse3,ssse3,sse4.1,sse4.2")]
    unsafe fn run_v3(&mut self, duration: f64, stop: impl FnMut(u64) -> bool) -> u64 {
        self.run_events(duration, stop)
    }

    /// The event loop (`run`), inlined into each instruction-set variant.
    #[inline(always)]
    fn run_events(&mut self, duration: f64, mut stop: impl FnMut(u64) -> bool) -> u64 {
        let mut end = self.now + duration;
        let mut events = 0u64;
        // the prefetches pay where the per-cell arrays or the tree outgrow the caches
        let prefetching = self.prefetching();
        self.collapsed = false;
        let mut check_time = self.time();
        loop {
            let next_block = if self.measuring {
                self.block_start + self.params.block
            } else {
                f64::INFINITY
            };
            let (i, top_time) = self.events.top();
            if !top_time.is_finite() {
                break;
            }
            let horizon = end.min(next_block);
            if top_time > horizon {
                if next_block <= end {
                    self.now = next_block;
                    self.flush_block();
                    continue;
                }
                break;
            }
            self.now = top_time.max(self.now);
            self.events.prefetch_path(i);
            self.ahead = NONE;
            if prefetching {
                if let Some(r) = self.events.runner_up(i) {
                    // the next event's records, loading while this event is processed
                    crate::event_tree::prefetch_record(self.book.as_ptr().wrapping_add(r));
                    crate::event_tree::prefetch_record(self.particles.as_ptr().wrapping_add(r));
                    self.ahead = r as u32;
                }
            }
            let j = self.book[i].partner;
            if j >= FACE_BASE {
                if j == OBSTACLE {
                    self.obstacle_hit(i);
                } else {
                    self.crossing(i, Face::from_code(j - FACE_BASE));
                }
            } else {
                let j = j as usize;
                if self.book[i].partner_traj != self.book[j].traj {
                    self.counts.stale += 1;
                    self.schedule(i);
                    continue;
                }
                self.collision(i, j);
            }
            events += 1;
            if self.now > REBASE_INTERVAL {
                let shift = self.now;
                self.rebase();
                end -= shift;
            }
            if events & 0xFFFF == 0 {
                let t = self.time();
                let rate = 65536.0 / ((t - check_time) * self.n as f64);
                check_time = t;
                // NaN (no time passed at all) counts as a collapse too
                self.collapsed = rate.is_nan() || rate > COLLAPSE_RATE;
                if self.collapsed || stop(events) {
                    // stopped early: the end time is where we are
                    end = self.now;
                    break;
                }
            }
        }
        // The dynamical state is left untouched (particles keep their local clocks), so
        // that splitting a run does not change it; `measured()` adds the pending segments.
        self.now = end.max(self.now);
        events
    }

    /// Whether the cache hints pay: the per-cell arrays or the event tree and the particle
    /// records outgrow the caches (one condition for the run loop and the crossings).
    #[inline(always)]
    fn prefetching(&self) -> bool {
        self.head.len() >= PREFETCH_MIN_CELLS || self.n > PREFETCH_MIN_PARTICLES
    }

    /// The particles whose current segment is not yet in the measurements (what the next
    /// `accumulate` of each would add), with the segment's length up to `now`.
    fn pending_segments(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.particles[..self.n]
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let dt = self.now - p.acc_t;
                (dt > 0.0).then_some((i, dt))
            })
    }

    /// The measurements up to `now`: completed blocks plus the open block plus every
    /// particle's pending segment (read-only, so reading does not perturb the run).
    pub fn measured(&self) -> Accumulators<D> {
        let mut acc = self.acc.clone();
        acc.derive_block_sums();
        if !self.measuring {
            return acc;
        }
        // The open block plus the pending segments, per cell, then onto the totals. The
        // open block is not copied (a large box's is gigabytes): the cells with pending
        // segments are few (at most N), so they are gathered, sorted by cell (and within a
        // cell by particle, the order of the sums), and added cell by cell.
        let q_count = Accumulators::<D>::QUANTITIES;
        let mut pending: Vec<(u32, u32)> = Vec::new();
        for (i, dt) in self.pending_segments() {
            let p = &self.particles[i];
            let (a2, a4) = segment_moments(dot(&p.v, &p.v), dt);
            acc.v2 += a2;
            acc.v4 += a4;
            pending.push((p.cell, i as u32));
        }
        pending.sort_unstable();
        let mut next = pending.iter().peekable();
        let mut open = [0.0; 8];
        for (c, block) in self.block_acc.chunks_exact(q_count).enumerate() {
            let open = &mut open[..q_count];
            open.copy_from_slice(block);
            while let Some(&(_, i)) = next.next_if(|&&(cell, _)| cell as usize == c) {
                let p = &self.particles[i as usize];
                add_segment(open, 0, &p.v, self.now - p.acc_t, self.params.mass);
            }
            for (q, v) in open.iter().enumerate() {
                acc.quantity_mut(q)[c] += v;
            }
        }
        acc.time += self.now - self.block_start;
        acc
    }

    /// The measurements up to now summed over the cells (count, momenta, kinetic energy,
    /// numbered as in `Accumulators`) with the time, blocks and velocity moments: what
    /// `measured` gives, summed, to rounding, without building the per-cell arrays
    /// (which are gigabytes for a large box).
    pub fn measured_totals(&self) -> MeasuredTotals {
        let q_count = Accumulators::<D>::QUANTITIES;
        let mut sums: Vec<f64> = (0..q_count)
            .map(|q| self.acc.quantity(q).iter().sum())
            .collect();
        let (mut time, mut v2, mut v4) = (self.acc.time, self.acc.v2, self.acc.v4);
        if self.measuring {
            for cell in self.block_acc.chunks_exact(q_count) {
                for (s, v) in sums.iter_mut().zip(cell) {
                    *s += v;
                }
            }
            let mut open = [0.0; 8];
            for (i, dt) in self.pending_segments() {
                let v = &self.particles[i].v;
                let (a2, a4) = add_segment(&mut open[..q_count], 0, v, dt, self.params.mass);
                v2 += a2;
                v4 += a4;
            }
            for (s, v) in sums.iter_mut().zip(&open) {
                *s += v;
            }
            time += self.now - self.block_start;
        }
        MeasuredTotals {
            time,
            blocks: self.acc.blocks,
            v2,
            v4,
            sums,
        }
    }

    /// Kinetic and potential energy of the current state.
    pub fn energies(&self) -> (f64, f64) {
        let m = self.params.mass;
        let ke: f64 = self
            .particles
            .iter()
            .map(|p| 0.5 * m * dot(&p.v, &p.v))
            .sum();
        let pe: f64 = self.particles.iter().map(|p| p.w).sum();
        (ke, pe)
    }

    /// Total momentum.
    pub fn momentum(&self) -> [f64; D] {
        let m = self.params.mass;
        std::array::from_fn(|k| self.particles.iter().map(|p| p.v[k]).sum::<f64>() * m)
    }

    /// Positions at the current time (all particles advanced, wrapped into the box).
    pub fn positions(&self) -> Vec<[f64; D]> {
        let lengths = self.grid().lengths();
        self.particles
            .iter()
            .map(|p| {
                let r = p.at(self.now);
                std::array::from_fn(|k| r[k].rem_euclid(lengths[k]))
            })
            .collect()
    }

    /// Replace the scheduled events (restoring a checkpoint).
    pub(crate) fn set_pending_events(&mut self, events: &[(f64, u32, u64)]) {
        for (i, &(time, partner, traj)) in events.iter().enumerate() {
            self.book[i].partner = partner;
            self.book[i].partner_traj = traj;
            self.events.set(i, time);
        }
    }
}

/// Random sequential insertion of n non-overlapping spheres of the given diameter, with
/// a bounded number of attempts (never hang) and a hash grid for O(1) overlap checks.
fn random_positions<const D: usize>(
    rng: &mut Rng,
    lengths: [f64; D],
    diameter: f64,
    n: usize,
    excluded: Option<([f64; D], f64)>,
) -> Result<Vec<[f64; D]>, SetupError> {
    let s2 = diameter * diameter;
    let max_attempts = 1000 * n.max(1) + 10_000;
    let gshape: [usize; D] =
        std::array::from_fn(|k| ((lengths[k] / diameter).floor() as usize).max(1));
    let gcells: usize = gshape.iter().product();
    let hash_index = |idx: &[usize; D]| idx.iter().zip(&gshape).fold(0, |f, (i, g)| f * g + i);
    let mut hash: Vec<Vec<usize>> = vec![Vec::new(); gcells];
    let mut out: Vec<[f64; D]> = Vec::with_capacity(n);
    let mut attempts = 0;
    let block = 3usize.pow(D as u32);
    while out.len() < n {
        attempts += 1;
        if attempts > max_attempts {
            return Err(SetupError::TooDense {
                placed: out.len(),
                requested: n,
            });
        }
        let p: [f64; D] = std::array::from_fn(|k| rng.uniform() * lengths[k]);
        if let Some((centre, radius)) = excluded {
            let d: [f64; D] = std::array::from_fn(|k| {
                let r = p[k] - centre[k];
                r - lengths[k] * (r / lengths[k]).round()
            });
            if dot(&d, &d) < radius * radius * (1.0 + 1e-9) {
                continue; // inside the obstacle
            }
        }
        let home: [usize; D] =
            std::array::from_fn(|k| ((p[k] / lengths[k]) * gshape[k] as f64) as usize % gshape[k]);
        let overlaps = (0..block).any(|m| {
            let mut rest = m;
            let idx: [usize; D] = std::array::from_fn(|k| {
                let off = [gshape[k] - 1, 0, 1][rest % 3];
                rest /= 3;
                (home[k] + off) % gshape[k]
            });
            hash[hash_index(&idx)].iter().any(|&q| {
                let d: [f64; D] = std::array::from_fn(|k| {
                    let r = out[q][k] - p[k];
                    r - lengths[k] * (r / lengths[k]).round()
                });
                dot(&d, &d) < s2 * (1.0 + 1e-9)
            })
        });
        if !overlaps {
            hash[hash_index(&home)].push(out.len());
            out.push(p);
        }
    }
    Ok(out)
}

/// Subtract the mean velocity (sums in particle order, axis by axis).
fn remove_mean<const D: usize>(v: &mut [[f64; D]]) {
    let n = v.len() as f64;
    for k in 0..D {
        let mean = v.iter().map(|vi| vi[k]).sum::<f64>() / n;
        for vi in v.iter_mut() {
            vi[k] -= mean;
        }
    }
}

/// The table of `Simulation::neighbour_offsets`: for axis k and coordinate c, the flat
/// offsets (c - 1) s_k, c s_k, (c + 1) s_k, periodic (s_k the stride of axis k).
fn neighbour_offsets<const D: usize>(grid: &CellGrid<D>) -> [Vec<[u32; 3]>; D] {
    let (shape, strides) = (grid.shape(), grid.strides());
    std::array::from_fn(|k| {
        let (n, s) = (shape[k], strides[k]);
        (0..n)
            .map(|c| [(c + n - 1) % n, c, (c + 1) % n].map(|v| (v * s) as u32))
            .collect()
    })
}

/// Time for a particle at local coordinate u in [0, h] moving with velocity v to reach a face.
#[inline(always)]
pub(crate) fn face_time(u: f64, v: f64, h: f64) -> f64 {
    // the sign of v is a coin toss: select, do not branch (same quotients as the branches)
    let distance = std::hint::select_unpredictable(v > 0.0, h - u, -u);
    std::hint::select_unpredictable(v == 0.0, f64::INFINITY, distance / v)
}

/// Grids of at least this many cells get the prefetches of `Simulation::prefetch_crossing`:
/// their per-cell arrays (~100 bytes a cell) outgrow the 2 MB second-level cache. In a
/// smaller grid the lines are there already and the hints only cost instructions
/// (measured: 0.98 at 3600 cells, 1.12 at 230400, 1.30 at 3.6e6).
pub(crate) const PREFETCH_MIN_CELLS: usize = 1 << 15;

/// ... or more particles than this: their records (~100 bytes each) and the event tree's
/// lower levels outgrow the first-level caches.
pub(crate) const PREFETCH_MIN_PARTICLES: usize = 4096;

/// Scheduled-event codes FACE_BASE + `Face::code()` (0..2D) mean a face crossing;
/// smaller values are collision partners.
pub(crate) const FACE_BASE: u32 = u32::MAX - 7;

/// End of a cell list.
pub(crate) const NONE: u32 = u32::MAX;

/// Scheduled-event code of a collision with the obstacle (above every face code).
pub(crate) const OBSTACLE: u32 = FACE_BASE + 6;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::Elastic;
    use std::f64::consts::TAU;

    fn params(alpha: f64, delta: f64, block: f64) -> Params {
        Params {
            alpha,
            delta,
            mass: 1.0,
            diameter: 1.0,
            block,
        }
    }

    fn setup(alpha: f64, delta: f64, w0: f64, n: usize, seed: u64) -> Simulation {
        setup_with(alpha, delta, w0, n, seed)
    }

    fn setup_with<R: CollisionRule>(
        alpha: f64,
        delta: f64,
        w0: f64,
        n: usize,
        seed: u64,
    ) -> Simulation<2, R> {
        let grid = CellGrid::new([40.0, 20.0], 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |[x, y]| {
            -w0 * ((TAU * x / 40.0).cos() + (TAU * y / 20.0).cos())
        })
        .unwrap();
        Simulation::random(params(alpha, delta, 50.0), pot, n, 1.0, seed).unwrap()
    }

    /// A 3D box 12 x 10 x 8 with the three-mode potential of amplitude w0.
    fn setup_3d<R: CollisionRule>(
        alpha: f64,
        delta: f64,
        w0: f64,
        n: usize,
        seed: u64,
    ) -> Simulation<3, R> {
        let l = [12.0, 10.0, 8.0];
        let grid = CellGrid::new(l, 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |r| {
            -w0 * (0..3).map(|k| (TAU * r[k] / l[k]).cos()).sum::<f64>()
        })
        .unwrap();
        Simulation::random(params(alpha, delta, 20.0), pot, n, 1.0, seed).unwrap()
    }

    /// Elastic spheres in a 16^3 box around a held obstacle of contact radius 4 at the
    /// centre, sourcing a Janus-like potential w0 e^{-r/4}(1 + cos theta) (0 inside).
    fn setup_obstacle(
        rule: crate::obstacle::SurfaceRule,
        w0: f64,
        seed: u64,
    ) -> Simulation<3, Elastic> {
        let l = [16.0; 3];
        let c = [8.0; 3];
        let grid = CellGrid::new(l, 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |r| {
            let d: [f64; 3] = std::array::from_fn(|k| r[k] - c[k]);
            let rr = dot(&d, &d).sqrt();
            if rr < 4.0 {
                0.0
            } else {
                w0 * (-rr / 4.0).exp() * (1.0 + d[2] / rr)
            }
        })
        .unwrap();
        let ob = Obstacle {
            centre: c,
            radius: 4.0,
            rule,
        };
        Simulation::random_around(params(1.0, 0.0, 20.0), pot, 300, 1.0, seed, Some(ob)).unwrap()
    }

    #[test]
    fn the_held_obstacle_takes_the_momentum_the_grains_lose_exactly() {
        use crate::obstacle::SurfaceRule;
        for rule in [SurfaceRule::BounceBack, SurfaceRule::Specular] {
            let mut s = setup_obstacle(rule, 1.5, 11);
            let (k0, u0) = s.energies();
            let p0 = s.momentum();
            s.run(300.0, |_| false);
            let held = *s.obstacle().unwrap();
            let imp = held.impulse;
            assert!(imp.hits > 500, "{rule:?}: {} hits", imp.hits);
            // Newton's third law: the grains' momentum change is minus all the obstacle got
            let p1 = s.momentum();
            for k in 0..3 {
                let balance = p1[k] - p0[k] + imp.contact[k] + imp.potential[k];
                assert!(balance.abs() < 1e-9, "{rule:?} axis {k}: {balance}");
            }
            assert!(imp.potential.iter().any(|v| v.abs() > 1.0)); // the potential does push
            let (k1, u1) = s.energies();
            assert!(
                ((k1 + u1) - (k0 + u0)).abs() < 1e-9 * (k0 + u0),
                "{rule:?}: energy"
            );
            // no grain inside, no overlap
            let r = s.positions();
            let g = s.geo;
            assert!(r.iter().all(|ri| {
                let d = g.separation(&held.obstacle.centre, ri);
                dot(&d, &d).sqrt() > 4.0 * (1.0 - 1e-9)
            }));
            assert!(s.find_overlap().is_none());
            // a specular surface exerts only normal impulses: no torque about the centre
            if rule == SurfaceRule::Specular {
                let scale = imp.contact.iter().map(|v| v.abs()).sum::<f64>() + imp.hits as f64;
                assert!(
                    imp.contact_torque.iter().all(|t| t.abs() < 1e-9 * scale),
                    "{:?}",
                    imp.contact_torque
                );
            } else {
                assert!(imp.contact_torque.iter().any(|t| t.abs() > 1.0));
            }
        }
    }

    #[test]
    fn an_obstacle_that_does_not_fit_or_lies_outside_is_refused() {
        use crate::obstacle::SurfaceRule;
        let grid = CellGrid::new([16.0; 3], 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |_| 0.0).unwrap();
        for (centre, radius) in [([8.0; 3], 7.6), ([8.0, 8.0, 17.0], 2.0), ([8.0; 3], -1.0)] {
            let ob = Obstacle {
                centre,
                radius,
                rule: SurfaceRule::Specular,
            };
            let err = Simulation::<3>::random_around(
                params(1.0, 0.0, 20.0),
                pot.clone(),
                10,
                1.0,
                1,
                Some(ob),
            );
            assert!(
                matches!(
                    err,
                    Err(SetupError::BadParameter {
                        name: "obstacle",
                        ..
                    })
                ),
                "{centre:?} {radius}"
            );
        }
    }

    #[test]
    fn initial_state_has_zero_momentum_and_exact_temperature() {
        let s = setup(0.85, 0.1643, 2.0, 200, 7);
        let [px, py] = s.momentum();
        assert!(px.abs() < 1e-12 && py.abs() < 1e-12);
        let (ke, _) = s.energies();
        assert!((ke / 200.0 - 1.0).abs() < 1e-12);
        assert!(s.find_overlap().is_none());
        let s3: Simulation<3> = setup_3d(0.85, 0.1643, 1.0, 300, 7);
        assert!(s3.momentum().iter().all(|p| p.abs() < 1e-12));
        // kinetic energy D/2 N T with D = 3
        assert!((s3.energies().0 / (1.5 * 300.0) - 1.0).abs() < 1e-12);
        assert!(s3.find_overlap().is_none());
    }

    #[test]
    fn elastic_dynamics_in_a_potential_conserves_energy_and_never_overlaps() {
        let mut s = setup(1.0, 0.0, 2.0, 150, 3);
        let (k0, p0) = s.energies();
        let e0 = k0 + p0;
        for _ in 0..20 {
            s.run(50.0, |_| false);
            assert!(s.find_overlap().is_none());
        }
        let (k1, p1) = s.energies();
        assert!(
            ((k1 + p1) - e0).abs() < 1e-10 * e0.abs().max(k0),
            "energy {e0} -> {}",
            k1 + p1
        );
        assert!(
            s.counts.collisions > 1000 && s.counts.crossings > 1000 && s.counts.reflections > 0
        );
    }

    #[test]
    fn elastic_dynamics_without_potential_conserves_energy_and_momentum() {
        // with W = 0 every crossing has dU = 0: only collisions change velocities, and an
        // elastic collision conserves both momentum and energy
        let mut s = setup(1.0, 0.0, 0.0, 150, 3);
        let mut s3: Simulation<3> = setup_3d(1.0, 0.0, 0.0, 200, 3);
        let (k0, k3) = (s.energies().0, s3.energies().0);
        s.run(1000.0, |_| false);
        s3.run(300.0, |_| false);
        for (p, k_before, k_after, collisions) in [
            (
                s.momentum().to_vec(),
                k0,
                s.energies().0,
                s.counts.collisions,
            ),
            (
                s3.momentum().to_vec(),
                k3,
                s3.energies().0,
                s3.counts.collisions,
            ),
        ] {
            assert!(p.iter().all(|c| c.abs() < 1e-11), "momentum {p:?}");
            assert!(((k_after - k_before) / k_before).abs() < 1e-12);
            assert!(collisions > 2000);
        }
        assert!(s.find_overlap().is_none() && s3.find_overlap().is_none());
    }

    #[test]
    fn collisions_conserve_momentum_without_potential() {
        let mut s = setup(0.85, 0.1643, 0.0, 200, 11);
        s.run(200.0, |_| false);
        let [px, py] = s.momentum();
        assert!(
            px.abs() < 1e-10 && py.abs() < 1e-10,
            "momentum ({px}, {py})"
        );
        assert!(s.counts.collisions > 1000);
        assert!(s.find_overlap().is_none());
        let mut s3: Simulation<3> = setup_3d(0.85, 0.1643, 0.0, 300, 11);
        s3.run(100.0, |_| false);
        assert!(s3.momentum().iter().all(|c| c.abs() < 1e-10));
        assert!(s3.counts.collisions > 1000);
        assert!(s3.find_overlap().is_none());
    }

    #[test]
    fn three_dimensional_elastic_gas_in_a_potential_conserves_energy() {
        let mut s: Simulation<3, Elastic> = setup_3d(1.0, 0.0, 1.5, 250, 5);
        let e0 = s.energies().0 + s.energies().1;
        for _ in 0..10 {
            s.run(40.0, |_| false);
            assert!(s.find_overlap().is_none());
        }
        let e1 = s.energies().0 + s.energies().1;
        assert!(((e1 - e0) / e0).abs() < 1e-11, "energy {e0} -> {e1}");
        let c = s.counts();
        assert!(c.collisions > 1000 && c.crossings > 10_000 && c.reflections > 100);
        // every particle is in the cell its position says
        let grid = s.grid().clone();
        for (i, r) in s.positions().iter().enumerate() {
            let expected = grid.flat(grid.cell_of(*r));
            // a particle sitting exactly on a face may be booked on either side
            if expected != s.particles[i].cell as usize {
                let u = s.local(i, &s.particles[i].at(s.now));
                assert!(u.iter().any(|&x| x.abs() < 1e-9 || (x - 1.0).abs() < 1e-9));
            }
        }
    }

    #[test]
    fn an_inelastic_collapse_stops_the_run() {
        // alpha = 0.3 without injection in a deep potential: disks pile into the wells and
        // the collision rate diverges; the run must stop instead of hanging
        let mut s = setup(0.3, 0.0, 2.0, 300, 5);
        let mut total = 0.0;
        while !s.collapsed() && total < 1e5 {
            s.run(100.0, |_| false);
            total += 100.0;
        }
        assert!(s.collapsed(), "no collapse detected in {total} time units");
        // a driven gas is never flagged
        let mut d = setup(0.85, 0.1643, 2.0, 300, 5);
        d.run(500.0, |_| false);
        assert!(!d.collapsed());
    }

    #[test]
    fn measured_totals_are_the_sums_of_the_measured_arrays() {
        let mut sim = setup(0.9, 0.1, 1.0, 60, 8);
        sim.start_measuring();
        sim.run(123.4, |_| false); // two closed blocks of 50 and an open one
        let (m, t) = (sim.measured(), sim.measured_totals());
        assert_eq!((t.blocks, t.time), (m.blocks, m.time));
        assert!((t.v2 - m.v2).abs() <= 1e-14 * m.v2 && (t.v4 - m.v4).abs() <= 1e-14 * m.v4);
        for q in 0..Accumulators::<2>::QUANTITIES {
            let total: f64 = m.quantity(q).iter().sum();
            let scale = m.quantity(q).iter().map(|v| v.abs()).sum::<f64>();
            assert!((t.sums[q] - total).abs() <= 1e-12 * scale, "quantity {q}");
        }
        // the count integral is N times the measured time
        assert!((t.sums[0] - 60.0 * t.time).abs() < 1e-9 * t.sums[0]);
    }

    /// The block sums `measured` derives (total / block length) are the sums of the block
    /// means taken block by block, and the block squares their squares.
    #[test]
    fn derived_block_sums_are_the_sums_of_the_block_means() {
        let mut sim = setup(0.9, 0.1, 1.0, 60, 4); // blocks of 50
        sim.run(20.0, |_| false);
        sim.start_measuring();
        let cells = sim.grid().n_cells();
        let q_count = Accumulators::<2>::QUANTITIES;
        let mut previous = vec![vec![0.0; cells]; q_count];
        let mut sums = vec![vec![0.0; cells]; q_count];
        let mut squares = vec![vec![0.0; cells]; q_count];
        for _ in 0..6 {
            sim.run(50.0, |_| false);
            let m = sim.measured();
            for q in 0..q_count {
                for c in 0..cells {
                    let mean = (m.quantity(q)[c] - previous[q][c]) / 50.0;
                    sums[q][c] += mean;
                    squares[q][c] += mean * mean;
                    previous[q][c] = m.quantity(q)[c];
                }
            }
        }
        let m = sim.measured();
        assert_eq!(m.blocks, 6);
        // the sums exactly (to rounding); the spread sum m^2 - (sum m)^2 / B, what the
        // error bars are made of, to the f32 precision it is kept in
        let b = 6.0;
        let mut worst: f64 = 0.0;
        for q in 0..q_count {
            for c in 0..cells {
                let scale = 1e-10 * (1.0 + sums[q][c].abs());
                assert!(
                    (m.block_sum[q][c] - sums[q][c]).abs() < scale,
                    "sum q {q} cell {c}"
                );
                let spread = squares[q][c] - sums[q][c] * sums[q][c] / b;
                let got = m.block_sq[q][c] - m.block_sum[q][c] * m.block_sum[q][c] / b;
                let error =
                    (got - spread).abs() / (spread.abs() + 1e-12 * squares[q][c].abs() + 1e-300);
                worst = worst.max(error);
            }
        }
        assert!(worst < 1e-5, "spread off by {worst:e} of itself");
    }

    #[test]
    fn both_instruction_sets_make_the_same_trajectories_bit_for_bit() {
        use crate::isa::{available, Isa};
        if !available(Isa::X86V3) {
            eprintln!("no x86-64-v3 on this CPU: only the baseline loop exists here");
            return;
        }
        // the same measuring run with each loop: (events, the two end states)
        fn both<const D: usize, R: CollisionRule>(
            start: Simulation<D, R>,
            duration: f64,
        ) -> (u64, Simulation<D, R>, Simulation<D, R>) {
            let (mut a, mut b) = (start.clone(), start);
            a.start_measuring();
            b.start_measuring();
            let ea = a.run_with(Isa::Baseline, duration, |_| false);
            let eb = b.run_with(Isa::X86V3, duration, |_| false);
            assert_eq!((ea, a.counts()), (eb, b.counts()));
            assert_eq!(a.to_bytes(), b.to_bytes());
            (ea, a, b)
        }
        // 2D in the two-mode well (crossings, reflections, collisions), and 3D around a
        // held obstacle with its impulses
        let (events, _, _) = both(setup(0.85, 0.1643, 2.0, 100, 7), 1000.0);
        assert!(events > 100_000, "{events} events");
        let obstacle = setup_obstacle(crate::obstacle::SurfaceRule::BounceBack, 3.0, 5);
        let (events, a, b) = both(obstacle, 100.0);
        assert!(events > 10_000, "{events} events");
        assert_eq!(a.obstacle(), b.obstacle());
    }

    #[test]
    fn deterministic() {
        let mut a = setup(0.85, 0.1643, 2.0, 100, 5);
        let mut b = setup(0.85, 0.1643, 2.0, 100, 5);
        a.run(300.0, |_| false);
        b.run(300.0, |_| false);
        assert_eq!(a.velocities(), b.velocities());
        assert_eq!(a.positions(), b.positions());
        let mut a3: Simulation<3> = setup_3d(0.85, 0.1643, 1.0, 100, 5);
        let mut b3: Simulation<3> = setup_3d(0.85, 0.1643, 1.0, 100, 5);
        a3.run(100.0, |_| false);
        b3.run(100.0, |_| false);
        assert_eq!(a3.to_bytes(), b3.to_bytes());
    }

    #[test]
    fn long_runs_rebase_the_time_origin() {
        let mut s = setup(0.85, 0.1643, 2.0, 60, 9);
        s.run(3000.0, |_| false);
        assert!(s.now <= REBASE_INTERVAL && (s.time() - 3000.0).abs() < 1e-9);
        assert!(s.find_overlap().is_none());
    }

    #[test]
    fn the_elastic_rule_is_the_delta_rule_at_alpha_1_delta_0_bit_for_bit() {
        let mut delta: Simulation = setup_with(1.0, 0.0, 1.0, 150, 4);
        let mut elastic: Simulation<2, Elastic> = setup_with(1.0, 0.0, 1.0, 150, 4);
        let e0: f64 = elastic.energies().0 + elastic.energies().1;
        delta.run(500.0, |_| false);
        elastic.run(500.0, |_| false);
        assert_eq!(delta.to_bytes(), elastic.to_bytes());
        let e1 = elastic.energies().0 + elastic.energies().1;
        assert!(
            ((e1 - e0) / e0).abs() < 1e-12,
            "energy drift {}",
            (e1 - e0) / e0
        );
        assert!(elastic.counts().collisions > 1000);
    }

    #[test]
    fn the_neighbourhood_is_the_periodic_block_of_cells_in_order() {
        let s2 = setup(0.85, 0.1643, 0.0, 10, 1);
        for i in 0..s2.n {
            let mut cells = Vec::new();
            s2.for_each_neighbour_cell(i, |c| cells.push(c));
            let [x, y] = s2.book[i].cidx.map(|v| v as usize);
            let [nx, ny] = s2.grid().shape();
            let want: Vec<usize> = [(x + nx - 1) % nx, x, (x + 1) % nx]
                .into_iter()
                .flat_map(|a| [(y + ny - 1) % ny, y, (y + 1) % ny].map(|b| a * ny + b))
                .collect();
            assert_eq!(cells, want, "axis 0 outermost, c - 1, c, c + 1");
        }
        let s: Simulation<3> = setup_3d(0.85, 0.1643, 0.0, 10, 1);
        let grid = s.grid().clone();
        for i in 0..s.n {
            let mut cells = Vec::new();
            s.for_each_neighbour_cell(i, |c| cells.push(c));
            let len = cells.len();
            assert_eq!(len, 27);
            let mut sorted = cells[..len].to_vec();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), 27, "distinct cells");
            let home = grid.unflat(s.particles[i].cell as usize);
            for &c in &cells[..len] {
                let idx = grid.unflat(c);
                for k in 0..3 {
                    let n = grid.shape()[k];
                    let d = (idx[k] + n - home[k]) % n;
                    assert!(d == 0 || d == 1 || d == n - 1);
                }
            }
        }
    }
}
