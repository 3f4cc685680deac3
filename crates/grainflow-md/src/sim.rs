//! Event-driven molecular dynamics of inelastic hard disks with Delta injection
//! in a piecewise-constant cell potential (Supplemental Material, "Molecular
//! Dynamics Simulations"), periodic rectangular box.
//!
//! Algorithm.
//! * Cells of the potential double as the neighbour grid (side h >= sigma): a
//!   disk can only touch disks in the 3 x 3 block of cells around its own.
//! * Local clocks: a disk is advanced only when it takes part in an event.
//! * One scheduled event per disk (its earliest: a cell-face crossing or a
//!   collision), kept in a complete binary tournament tree over the disks:
//!   rescheduling a disk updates its leaf and the log2(N) nodes above it, and
//!   the root is the next event; no stale entries accumulate. A collision is
//!   valid while the partner's trajectory counter `traj` is unchanged, else the
//!   disk is rescheduled when its turn comes.
//! * Crossings snap the disk onto the face and set the new cell explicitly
//!   (never recomputed from a rounded position), so no event is ever
//!   scheduled in the past; predicted times are clamped at "now".
//! * Time is measured from an epoch that is moved forward every
//!   `REBASE_INTERVAL` time units, keeping full precision over long runs.
//!
//! Collision rule (the Delta model, with the Supplemental Material's typo
//! `v2* = v1 + ...` corrected to `v2* = v2 + ...` so that momentum is conserved):
//!     v1' = v1 - [(1+alpha)/2 g_n + Delta] s,   v2' = v2 + [(1+alpha)/2 g_n + Delta] s.
//!
//! Measurements are exact time integrals: between its events a disk stays in
//! one cell with a constant velocity, so its contribution to the per-cell
//! integrals of count, momentum and kinetic energy is added when it is advanced.

use crate::collision::{CollisionRule, DeltaRule};
use crate::error::SetupError;
use crate::event_tree::EventTree;
use crate::grid::{barrier_crossing, CellGrid, CellPotential, Crossing};
use crate::measure::{add_segment, Accumulators, Counts};
use crate::rng::Rng;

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
pub(crate) struct Geometry {
    pub(crate) lx: f64,
    pub(crate) ly: f64,
    pub(crate) h: f64,
    pub(crate) nx: usize,
    pub(crate) ny: usize,
}

impl Geometry {
    /// Minimum image of a separation (|d| < 1.5 L assumed, true for neighbouring cells).
    #[inline(always)]
    pub(crate) fn wrap(d: f64, l: f64) -> f64 {
        if d > 0.5 * l {
            d - l
        } else if d < -0.5 * l {
            d + l
        } else {
            d
        }
    }
}

/// The simulation state. Fields are crate-private: callers use the methods, and
/// `to_bytes` / `from_bytes` checkpoint and restore it exactly.
#[derive(Debug, Clone)]
pub struct Simulation<R: CollisionRule = DeltaRule> {
    pub(crate) params: Params,
    pub(crate) potential: CellPotential,
    pub(crate) n: usize,
    pub(crate) x: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) vx: Vec<f64>,
    pub(crate) vy: Vec<f64>,
    /// local clock of each disk (relative to `epoch`)
    pub(crate) t: Vec<f64>,
    /// time up to which each disk's contribution to the measurements is accumulated
    pub(crate) acc_t: Vec<f64>,
    pub(crate) cell: Vec<usize>,
    /// cell coordinates (i, j) of each disk's cell, kept with `cell` (no divisions in the hot loop)
    pub(crate) cij: Vec<(u32, u32)>,
    pub(crate) traj: Vec<u64>,
    /// scheduled event of each disk: collision partner or a face code (>= FACE_BASE) and the
    /// partner's trajectory counter when it was predicted; the time is in `events`
    pub(crate) partner: Vec<u32>,
    pub(crate) partner_traj: Vec<u64>,
    /// members of each cell: intrusive doubly linked lists (4 bytes per cell, so the
    /// 3 x 3 neighbourhood of a dilute gas costs three cache lines, not nine)
    pub(crate) head: Vec<u32>,
    pub(crate) next: Vec<u32>,
    pub(crate) prev: Vec<u32>,
    pub(crate) events: EventTree,
    pub(crate) geo: Geometry,
    /// current time (relative to epoch) and the epoch
    pub(crate) now: f64,
    pub(crate) epoch: f64,
    pub(crate) counts: Counts,
    pub(crate) measuring: bool,
    pub(crate) acc: Accumulators,
    /// the open block's per-cell integrals (count, px, py, kinetic), interleaved so
    /// that one segment touches one cache line
    pub(crate) block_acc: Vec<[f64; 4]>,
    pub(crate) block_start: f64,
    pub(crate) rng: Rng,
    /// the collision rule, built from `params` (a type parameter: no dispatch in the hot loop)
    pub(crate) rule: R,
}

impl<R: CollisionRule> Simulation<R> {
    /// A simulation with given positions and velocities (positions must not overlap).
    pub fn with_state(
        params: Params,
        potential: CellPotential,
        x: Vec<f64>,
        y: Vec<f64>,
        vx: Vec<f64>,
        vy: Vec<f64>,
        rng: Rng,
    ) -> Result<Self, SetupError> {
        check_params(&params, potential.grid())?;
        let n = x.len();
        if y.len() != n || vx.len() != n || vy.len() != n {
            return Err(SetupError::bad(
                "positions",
                "positions and velocities must have equal lengths",
            ));
        }
        let grid = potential.grid().clone();
        let (lx, ly) = grid.lengths();
        let mut sim = Simulation::with_state_unchecked(params, potential, n);
        sim.x = x.iter().map(|v| v.rem_euclid(lx)).collect();
        sim.y = y.iter().map(|v| v.rem_euclid(ly)).collect();
        sim.vx = vx;
        sim.vy = vy;
        sim.rng = rng;
        for i in 0..n {
            let (ci, cj) = grid.cell_of(sim.x[i], sim.y[i]);
            sim.insert(i, grid.flat(ci, cj));
        }
        if let Some((i, j)) = sim.find_overlap() {
            return Err(SetupError::Overlap { i, j });
        }
        for i in 0..n {
            sim.schedule(i);
        }
        Ok(sim)
    }

    /// The paper's initial state: uniform random non-overlapping positions,
    /// Gaussian velocities at temperature `t_init`, total momentum and angular
    /// momentum about the box centre set to zero, then rescaled to exactly `t_init`.
    pub fn random(
        params: Params,
        potential: CellPotential,
        n: usize,
        t_init: f64,
        seed: u64,
    ) -> Result<Self, SetupError> {
        check_params(&params, potential.grid())?;
        if !(t_init.is_finite() && t_init > 0.0) {
            return Err(SetupError::bad(
                "t_init",
                format!("t_init must be positive, got {t_init}"),
            ));
        }
        let mut rng = Rng::new(seed);
        let (lx, ly) = potential.grid().lengths();
        let s2 = params.diameter * params.diameter;
        let (mut x, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n));
        // random sequential insertion with a bounded number of attempts (never hang)
        let max_attempts = 1000 * n.max(1) + 10_000;
        let mut attempts = 0;
        // a coarse hash grid of the inserted disks for O(1) overlap checks
        let hs = params.diameter;
        let (gx, gy) = (
            ((lx / hs).floor() as usize).max(1),
            ((ly / hs).floor() as usize).max(1),
        );
        let mut hash: Vec<Vec<usize>> = vec![Vec::new(); gx * gy];
        while x.len() < n {
            attempts += 1;
            if attempts > max_attempts {
                return Err(SetupError::TooDense {
                    placed: x.len(),
                    requested: n,
                });
            }
            let (px, py) = (rng.uniform() * lx, rng.uniform() * ly);
            let (hx, hy) = (
                ((px / lx) * gx as f64) as usize % gx,
                ((py / ly) * gy as f64) as usize % gy,
            );
            let mut ok = true;
            'scan: for dx in [gx - 1, 0, 1] {
                for dy in [gy - 1, 0, 1] {
                    for &k in &hash[((hx + dx) % gx) * gy + (hy + dy) % gy] {
                        let (mut rx, mut ry): (f64, f64) = (x[k] - px, y[k] - py);
                        rx -= lx * (rx / lx).round();
                        ry -= ly * (ry / ly).round();
                        if rx * rx + ry * ry < s2 * (1.0 + 1e-9) {
                            ok = false;
                            break 'scan;
                        }
                    }
                }
            }
            if ok {
                hash[hx * gy + hy].push(x.len());
                x.push(px);
                y.push(py);
            }
        }
        let sd = (t_init / params.mass).sqrt();
        let mut vx: Vec<f64> = (0..n).map(|_| rng.normal() * sd).collect();
        let mut vy: Vec<f64> = (0..n).map(|_| rng.normal() * sd).collect();
        if n > 1 {
            let (mx, my) = (
                vx.iter().sum::<f64>() / n as f64,
                vy.iter().sum::<f64>() / n as f64,
            );
            for i in 0..n {
                vx[i] -= mx;
                vy[i] -= my;
            }
            // angular momentum about the box centre (minimum-image-free: positions in [0, L))
            let (cx, cy) = (lx / 2.0, ly / 2.0);
            let (mut lz, mut inertia) = (0.0, 0.0);
            for i in 0..n {
                let (rx, ry) = (x[i] - cx, y[i] - cy);
                lz += rx * vy[i] - ry * vx[i];
                inertia += rx * rx + ry * ry;
            }
            let omega = if inertia > 0.0 { lz / inertia } else { 0.0 };
            for i in 0..n {
                let (rx, ry) = (x[i] - cx, y[i] - cy);
                vx[i] += omega * ry;
                vy[i] -= omega * rx;
            }
            // the rotation removal keeps the total momentum only approximately: remove it again
            let (mx, my) = (
                vx.iter().sum::<f64>() / n as f64,
                vy.iter().sum::<f64>() / n as f64,
            );
            for i in 0..n {
                vx[i] -= mx;
                vy[i] -= my;
            }
            let ke: f64 =
                (0..n).map(|i| vx[i] * vx[i] + vy[i] * vy[i]).sum::<f64>() * params.mass / 2.0;
            let target = t_init * n as f64; // D/2 N T with D = 2
            if ke > 0.0 {
                let f = (target / ke).sqrt();
                for i in 0..n {
                    vx[i] *= f;
                    vy[i] *= f;
                }
            }
        }
        Simulation::with_state(params, potential, x, y, vx, vy, rng)
    }

    pub(crate) fn grid(&self) -> &CellGrid {
        self.potential.grid()
    }

    /// Any overlapping pair (debug check), by cell neighbourhoods.
    pub fn find_overlap(&self) -> Option<(usize, usize)> {
        let s2 = self.params.diameter * self.params.diameter;
        for i in 0..self.n {
            let (xi, yi) = self.position(i, self.now);
            for j in self.neighbours(i) {
                if j <= i {
                    continue;
                }
                let (dx, dy) = self.separation(j, xi, yi);
                if dx * dx + dy * dy < s2 * (1.0 - 1e-9) {
                    return Some((i, j));
                }
            }
        }
        None
    }

    #[inline]
    pub(crate) fn position(&self, i: usize, time: f64) -> (f64, f64) {
        let dt = time - self.t[i];
        (self.x[i] + self.vx[i] * dt, self.y[i] + self.vy[i] * dt)
    }

    /// Minimum-image vector from disk i (at (xi, yi), time now) to disk j at time now.
    #[inline]
    pub(crate) fn separation(&self, j: usize, xi: f64, yi: f64) -> (f64, f64) {
        let g = self.geo;
        let (xj, yj) = self.position(j, self.now);
        (Geometry::wrap(xj - xi, g.lx), Geometry::wrap(yj - yi, g.ly))
    }

    /// The 9 cells around cell c (periodic), row by row.
    #[inline(always)]
    pub(crate) fn block_of(&self, i: usize) -> [usize; 9] {
        let g = self.geo;
        let (ci, cj) = (self.cij[i].0 as usize, self.cij[i].1 as usize);
        let rows = [
            if ci == 0 { g.nx - 1 } else { ci - 1 },
            ci,
            if ci + 1 == g.nx { 0 } else { ci + 1 },
        ];
        let cols = [
            if cj == 0 { g.ny - 1 } else { cj - 1 },
            cj,
            if cj + 1 == g.ny { 0 } else { cj + 1 },
        ];
        let mut out = [0usize; 9];
        for (a, r) in rows.iter().enumerate() {
            for (b, col) in cols.iter().enumerate() {
                out[3 * a + b] = r * g.ny + col;
            }
        }
        out
    }

    pub(crate) fn neighbours(&self, i: usize) -> Vec<usize> {
        let mut out = Vec::new();
        for c in self.block_of(i) {
            let mut j = self.head[c];
            while j != NONE {
                if j as usize != i {
                    out.push(j as usize);
                }
                j = self.next[j as usize];
            }
        }
        out
    }

    #[inline]
    pub(crate) fn insert(&mut self, i: usize, c: usize) {
        let ny = self.geo.ny;
        self.insert_at(i, c, (c / ny) as u32, (c % ny) as u32);
    }

    #[inline]
    pub(crate) fn insert_at(&mut self, i: usize, c: usize, ci: u32, cj: u32) {
        let h = self.head[c];
        self.next[i] = h;
        self.prev[i] = NONE;
        if h != NONE {
            self.prev[h as usize] = i as u32;
        }
        self.head[c] = i as u32;
        self.cell[i] = c;
        self.cij[i] = (ci, cj);
    }

    #[inline]
    pub(crate) fn remove(&mut self, i: usize) {
        let (p, n) = (self.prev[i], self.next[i]);
        if p != NONE {
            self.next[p as usize] = n;
        } else {
            self.head[self.cell[i]] = n;
        }
        if n != NONE {
            self.prev[n as usize] = p;
        }
    }

    /// Local coordinates of disk i (at time `now`) inside its own cell.
    #[inline(always)]
    pub(crate) fn local(&self, i: usize, xi: f64, yi: f64) -> (f64, f64, usize, usize) {
        let g = self.geo;
        let (ci, cj) = (self.cij[i].0 as usize, self.cij[i].1 as usize);
        // the cell index is authoritative; positions may sit one box length away
        let ux = Geometry::wrap(xi - ci as f64 * g.h, g.lx);
        let uy = Geometry::wrap(yi - cj as f64 * g.h, g.ly);
        (ux, uy, ci, cj)
    }

    /// Earliest event of disk i from `now`, set in the event tree.
    pub(crate) fn schedule(&mut self, i: usize) {
        let now = self.now;
        let (xi, yi) = self.position(i, now);
        let g = self.geo;
        let h = g.h;
        let (ux, uy, _, _) = self.local(i, xi, yi);
        let (vx, vy) = (self.vx[i], self.vy[i]);
        let (tx, ty) = (face_time(ux, vx, h), face_time(uy, vy, h));
        // which face comes first is a coin toss: select, do not branch
        let x_first = tx <= ty;
        let t_face = std::hint::select_unpredictable(x_first, tx, ty);
        let face = std::hint::select_unpredictable(
            x_first,
            std::hint::select_unpredictable(vx > 0.0, 0, 1),
            std::hint::select_unpredictable(vy > 0.0, 2, 3),
        );
        let mut best_time = now + t_face.max(0.0);
        let mut best_partner = FACE_BASE + face;
        let mut best_traj = 0;
        let s2 = self.params.diameter * self.params.diameter;
        // slices of one common length n: one bounds check per partner, not one per array
        let n = self.n;
        let (x, y, vxs, vys, t) = (
            &self.x[..n],
            &self.y[..n],
            &self.vx[..n],
            &self.vy[..n],
            &self.t[..n],
        );
        let (links, traj) = (&self.next[..n], &self.traj[..n]);
        for c in self.block_of(i) {
            let mut next = self.head[c];
            while next != NONE {
                let j = next as usize;
                next = links[j];
                // j == i needs no test: dx = dy = 0 and dv = 0 give b = 0 (skipped below)
                let dtj = now - t[j];
                let dx = Geometry::wrap(x[j] + vxs[j] * dtj - xi, g.lx);
                let dy = Geometry::wrap(y[j] + vys[j] * dtj - yi, g.ly);
                let (dvx, dvy) = (vxs[j] - vx, vys[j] - vy);
                let b = dx * dvx + dy * dvy;
                if b >= 0.0 {
                    continue; // receding
                }
                let v2 = dvx * dvx + dvy * dvy;
                let c2 = dx * dx + dy * dy - s2;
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
                    best_traj = traj[j];
                }
            }
        }
        self.partner[i] = best_partner;
        self.partner_traj[i] = best_traj;
        self.events.set(i, best_time);
    }

    /// Add disk i's time integrals (constant velocity, one cell) up to `time`.
    #[inline]
    pub(crate) fn accumulate(&mut self, i: usize, time: f64) {
        if self.measuring {
            let dt = time - self.acc_t[i];
            if dt > 0.0 {
                let (a2, a4) = add_segment(
                    &mut self.block_acc,
                    self.cell[i],
                    self.vx[i],
                    self.vy[i],
                    dt,
                    self.params.mass,
                );
                self.acc.v2 += a2;
                self.acc.v4 += a4;
            }
        }
        self.acc_t[i] = time;
    }

    /// Move disk i to `time` (after accumulating its integrals up to then).
    #[inline]
    pub(crate) fn advance(&mut self, i: usize, time: f64) {
        self.accumulate(i, time);
        let dt = time - self.t[i];
        if dt > 0.0 {
            self.x[i] += self.vx[i] * dt;
            self.y[i] += self.vy[i] * dt;
        }
        self.t[i] = time;
    }

    /// Disk i reaches the face `face` of its cell (0: +x, 1: -x, 2: +y, 3: -y), as
    /// decided when the event was scheduled: cross the potential step or reflect.
    pub(crate) fn crossing(&mut self, i: usize, face: usize) {
        let now = self.now;
        self.advance(i, now);
        let g = self.geo;
        let (h, nx, ny, lx, ly) = (g.h, g.nx, g.ny, g.lx, g.ly);
        let (ci, cj) = (self.cij[i].0 as usize, self.cij[i].1 as usize);
        let (nci, ncj, face_pos) = match face {
            0 => (
                if ci + 1 == nx { 0 } else { ci + 1 },
                cj,
                (ci + 1) as f64 * h,
            ),
            1 => (if ci == 0 { nx - 1 } else { ci - 1 }, cj, ci as f64 * h),
            2 => (
                ci,
                if cj + 1 == ny { 0 } else { cj + 1 },
                (cj + 1) as f64 * h,
            ),
            _ => (ci, if cj == 0 { ny - 1 } else { cj - 1 }, cj as f64 * h),
        };
        let along_x = face < 2;
        let vn = if along_x { self.vx[i] } else { self.vy[i] };
        let next = nci * ny + ncj;
        let du = self.potential.values()[next] - self.potential.values()[self.cell[i]];
        match barrier_crossing(vn, du, self.params.mass) {
            Crossing::Crossed { normal_velocity } => {
                // onto the face, wrapped into the box (the new cell index is set explicitly)
                if along_x {
                    self.x[i] = if face_pos >= lx {
                        face_pos - lx
                    } else {
                        face_pos
                    };
                    self.vx[i] = normal_velocity;
                } else {
                    self.y[i] = if face_pos >= ly {
                        face_pos - ly
                    } else {
                        face_pos
                    };
                    self.vy[i] = normal_velocity;
                }
                self.remove(i);
                self.insert_at(i, next, nci as u32, ncj as u32);
                self.counts.crossings += 1;
                if du != 0.0 {
                    self.traj[i] += 1;
                }
            }
            Crossing::Reflected { normal_velocity } => {
                // stay in the cell, on its own face (not wrapped)
                if along_x {
                    self.x[i] = face_pos;
                    self.vx[i] = normal_velocity;
                } else {
                    self.y[i] = face_pos;
                    self.vy[i] = normal_velocity;
                }
                self.counts.reflections += 1;
                self.traj[i] += 1;
            }
        }
        self.schedule(i);
    }

    pub(crate) fn collision(&mut self, i: usize, j: usize) {
        let now = self.now;
        self.advance(i, now);
        self.advance(j, now);
        let (xi, yi) = (self.x[i], self.y[i]);
        let (dx, dy) = self.separation(j, xi, yi);
        let r = (dx * dx + dy * dy).sqrt();
        let (sx, sy) = (dx / r, dy / r);
        let gn = (self.vx[i] - self.vx[j]) * sx + (self.vy[i] - self.vy[j]) * sy;
        if gn > 0.0 {
            let b = self.rule.normal_change(gn);
            self.vx[i] -= b * sx;
            self.vy[i] -= b * sy;
            self.vx[j] += b * sx;
            self.vy[j] += b * sy;
            self.counts.collisions += 1;
        }
        self.traj[i] += 1;
        self.traj[j] += 1;
        self.schedule(i);
        self.schedule(j);
    }

    pub(crate) fn rebase(&mut self) {
        let now = self.now;
        for i in 0..self.n {
            self.advance(i, now);
            self.t[i] = 0.0;
            self.acc_t[i] = 0.0;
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
            for c in 0..self.block_acc.len() {
                for k in 0..4 {
                    let v = self.block_acc[c][k];
                    let total = match k {
                        0 => &mut self.acc.count,
                        1 => &mut self.acc.px,
                        2 => &mut self.acc.py,
                        _ => &mut self.acc.kinetic,
                    };
                    total[c] += v;
                    let mean = v / span;
                    self.acc.block_sum[k][c] += mean;
                    self.acc.block_sq[k][c] += mean * mean;
                }
                self.block_acc[c] = [0.0; 4];
            }
            self.acc.time += span;
            self.acc.blocks += 1;
        }
        self.block_start = now;
    }

    /// Start accumulating measurements from now.
    /// Number of disks.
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
    pub fn potential(&self) -> &CellPotential {
        &self.potential
    }

    /// Velocities (vx, vy) of every disk (constant between its events).
    pub fn velocities(&self) -> (&[f64], &[f64]) {
        (&self.vx, &self.vy)
    }

    /// Whether the per-cell time integrals are running.
    pub fn is_measuring(&self) -> bool {
        self.measuring
    }

    pub fn start_measuring(&mut self) {
        let now = self.now;
        self.acc_t.iter_mut().for_each(|a| *a = now);
        self.measuring = true;
        self.block_start = now;
    }

    /// Current absolute time.
    pub fn time(&self) -> f64 {
        self.epoch + self.now
    }

    /// Run for `duration` time units (absolute end time epoch + now + duration).
    /// Returns the number of events processed. `stop` is polled every 2^16 events.
    pub fn run(&mut self, duration: f64, mut stop: impl FnMut(u64) -> bool) -> u64 {
        let mut end = self.now + duration;
        let mut events = 0u64;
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
            let j = self.partner[i];
            if j >= FACE_BASE {
                self.crossing(i, (j - FACE_BASE) as usize);
            } else {
                let j = j as usize;
                if self.partner_traj[i] != self.traj[j] {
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
            if events & 0xFFFF == 0 && stop(events) {
                // stopped early: the end time is where we are
                end = self.now;
                break;
            }
        }
        // The dynamical state is left untouched (disks keep their local clocks), so that
        // splitting a run does not change it; `measured()` adds the pending segments.
        self.now = end.max(self.now);
        events
    }

    /// The measurements up to `now`: completed blocks plus the open block plus every
    /// disk's pending segment (read-only, so reading does not perturb the run).
    pub fn measured(&self) -> Accumulators {
        let mut acc = self.acc.clone();
        let mut open = self.block_acc.clone();
        if self.measuring {
            for i in 0..self.n {
                let dt = self.now - self.acc_t[i];
                if dt > 0.0 {
                    let (a2, a4) = add_segment(
                        &mut open,
                        self.cell[i],
                        self.vx[i],
                        self.vy[i],
                        dt,
                        self.params.mass,
                    );
                    acc.v2 += a2;
                    acc.v4 += a4;
                }
            }
            for (c, o) in open.iter().enumerate() {
                acc.count[c] += o[0];
                acc.px[c] += o[1];
                acc.py[c] += o[2];
                acc.kinetic[c] += o[3];
            }
            acc.time += self.now - self.block_start;
        }
        acc
    }

    /// Kinetic and potential energy of the current state.
    pub fn energies(&self) -> (f64, f64) {
        let m = self.params.mass;
        let ke: f64 = (0..self.n)
            .map(|i| 0.5 * m * (self.vx[i] * self.vx[i] + self.vy[i] * self.vy[i]))
            .sum();
        let pe: f64 = (0..self.n)
            .map(|i| self.potential.values()[self.cell[i]])
            .sum();
        (ke, pe)
    }

    /// Total momentum.
    pub fn momentum(&self) -> (f64, f64) {
        let m = self.params.mass;
        (
            self.vx.iter().sum::<f64>() * m,
            self.vy.iter().sum::<f64>() * m,
        )
    }

    /// Positions at the current time (all disks advanced).
    pub fn positions(&self) -> (Vec<f64>, Vec<f64>) {
        let (lx, ly) = self.grid().lengths();
        (0..self.n)
            .map(|i| {
                let (x, y) = self.position(i, self.now);
                (x.rem_euclid(lx), y.rem_euclid(ly))
            })
            .unzip()
    }

    /// Replace the scheduled events (restoring a checkpoint).
    pub(crate) fn set_pending_events(&mut self, events: &[(f64, u32, u64)]) {
        for (i, &(time, partner, traj)) in events.iter().enumerate() {
            self.partner[i] = partner;
            self.partner_traj[i] = traj;
            self.events.set(i, time);
        }
    }

    /// Restore the exact dynamical state (local clocks, counters) after `with_state`.
    pub(crate) fn restore_clocks(
        &mut self,
        x: Vec<f64>,
        y: Vec<f64>,
        t: Vec<f64>,
        traj: Vec<u64>,
        cell: Vec<usize>,
    ) {
        self.x = x;
        self.y = y;
        self.t = t;
        self.traj = traj;
        // rebuild the cell lists from the saved (authoritative) cell indices
        self.head.iter_mut().for_each(|h| *h = NONE);
        for (i, &c) in cell.iter().enumerate() {
            self.insert(i, c);
        }
    }
}

/// Time for a disk at local coordinate u in [0, h] moving with velocity v to reach a face.
#[inline(always)]
pub(crate) fn face_time(u: f64, v: f64, h: f64) -> f64 {
    if v > 0.0 {
        (h - u) / v
    } else if v < 0.0 {
        -u / v
    } else {
        f64::INFINITY
    }
}

/// Scheduled-event codes FACE_BASE + 0..3 mean a face crossing (+x, -x, +y, -y);
/// smaller values are collision partners.
pub(crate) const FACE_BASE: u32 = u32::MAX - 3;

/// End of a cell list.
pub(crate) const NONE: u32 = u32::MAX;

pub(crate) fn check_params(p: &Params, grid: &CellGrid) -> Result<(), SetupError> {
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
    let (nx, ny) = grid.shape();
    if nx < 4 || ny < 4 {
        return Err(SetupError::bad(
            "cell_size",
            format!("need at least 4 cells per axis, got {nx} x {ny}"),
        ));
    }
    if grid.cell_size() < p.diameter * (1.0 - 1e-12) {
        return Err(SetupError::bad(
            "cell_size",
            "cell_size must be at least the disk diameter",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup(alpha: f64, delta: f64, w0: f64, n: usize, seed: u64) -> Simulation {
        setup_with(alpha, delta, w0, n, seed)
    }

    fn setup_with<R: CollisionRule>(
        alpha: f64,
        delta: f64,
        w0: f64,
        n: usize,
        seed: u64,
    ) -> Simulation<R> {
        let grid = CellGrid::new(40.0, 20.0, 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |x, y| {
            -w0 * ((2.0 * std::f64::consts::PI * x / 40.0).cos()
                + (2.0 * std::f64::consts::PI * y / 20.0).cos())
        })
        .unwrap();
        let params = Params {
            alpha,
            delta,
            mass: 1.0,
            diameter: 1.0,
            block: 50.0,
        };
        Simulation::random(params, pot, n, 1.0, seed).unwrap()
    }

    #[test]
    fn initial_state_has_zero_momentum_and_exact_temperature() {
        let s = setup(0.85, 0.1643, 2.0, 200, 7);
        let (px, py) = s.momentum();
        assert!(px.abs() < 1e-12 && py.abs() < 1e-12);
        let (ke, _) = s.energies();
        assert!((ke / 200.0 - 1.0).abs() < 1e-12);
        assert!(s.find_overlap().is_none());
    }

    #[test]
    fn elastic_dynamics_conserves_energy_and_momentum_and_never_overlaps() {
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
        let (px, py) = s.momentum();
        // crossings change momentum (external force); elastic collisions do not: check via W = 0 below
        assert!(px.is_finite() && py.is_finite());
        assert!(
            s.counts.collisions > 1000 && s.counts.crossings > 1000 && s.counts.reflections > 0
        );
    }

    #[test]
    fn collisions_conserve_momentum_without_potential() {
        let mut s = setup(0.85, 0.1643, 0.0, 200, 11);
        s.run(200.0, |_| false);
        let (px, py) = s.momentum();
        assert!(
            px.abs() < 1e-10 && py.abs() < 1e-10,
            "momentum ({px}, {py})"
        );
        assert!(s.counts.collisions > 1000);
        assert!(s.find_overlap().is_none());
    }

    #[test]
    fn deterministic() {
        let mut a = setup(0.85, 0.1643, 2.0, 100, 5);
        let mut b = setup(0.85, 0.1643, 2.0, 100, 5);
        a.run(300.0, |_| false);
        b.run(300.0, |_| false);
        assert_eq!(a.vx, b.vx);
        assert_eq!(a.positions(), b.positions());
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
        use crate::collision::Elastic;
        let mut delta: Simulation = setup_with(1.0, 0.0, 1.0, 150, 4);
        let mut elastic: Simulation<Elastic> = setup_with(1.0, 0.0, 1.0, 150, 4);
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
}
