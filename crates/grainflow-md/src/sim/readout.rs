//! Read-out: the measured integrals (completed blocks, the open block and every pending
//! segment, without perturbing the run), their totals, energies, momentum, the state.

use super::*;

impl<const D: usize, R: CollisionRule> Simulation<D, R> {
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

    /// The collisional transfer along axis 0 per slab measured so far (`Transfer`; the
    /// collisions are instantaneous, so nothing is pending).
    pub fn transfer(&self) -> &Transfer<D> {
        &self.transfer
    }

    /// The wall layer measured so far (`WallLayer`), with every particle's pending flight
    /// (read-only, as `measured`); None when it is not being measured.
    pub fn wall_layer(&self) -> Option<WallLayer<D>> {
        let mut layer = self.wall_layer.clone()?;
        if self.measuring {
            for (i, dt) in self.pending_segments() {
                let p = &self.particles[i];
                let d0 = self
                    .geo
                    .flight_separation(&layer.centre, &p.at(p.acc_t), &p.v, dt);
                layer.add_flight(&d0, &p.v, dt, self.params.mass);
            }
        }
        Some(layer)
    }

    /// The particles whose current segment is not yet in the measurements (what the next
    /// `accumulate` of each would add), with the segment's length up to `now`.
    pub(super) fn pending_segments(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.particles[..self.n]
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let dt = self.now - p.acc_t;
                (dt > 0.0).then_some((i, dt))
            })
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

    /// Velocities of every particle (constant between its events).
    pub fn velocities(&self) -> Vec<[f64; D]> {
        self.particles.iter().map(|p| p.v).collect()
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

    /// The time measured so far (completed blocks plus the open one; 0 before measuring).
    pub fn measured_time(&self) -> f64 {
        if self.measuring {
            self.acc.time + (self.now - self.block_start)
        } else {
            self.acc.time
        }
    }
}
