//! Prediction: a particle's earliest event (a face crossing, a collision with a
//! neighbour, a hit on the obstacle), set in the event tree.

use super::*;

impl<const D: usize, R: CollisionRule> Simulation<D, R> {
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
}

/// Time for a particle at local coordinate u in [0, h] moving with velocity v to reach a face.
#[inline(always)]
pub(crate) fn face_time(u: f64, v: f64, h: f64) -> f64 {
    // the sign of v is a coin toss: select, do not branch (same quotients as the branches)
    let distance = std::hint::select_unpredictable(v > 0.0, h - u, -u);
    std::hint::select_unpredictable(v == 0.0, f64::INFINITY, distance / v)
}
