//! Event handling: advancing a particle (and its exact measurement segment), face
//! crossings through the potential step, collisions by the rule R, hits on the obstacle.

use super::*;

impl<const D: usize, R: CollisionRule> Simulation<D, R> {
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
                let thermal_speed = (ob.temperature / m).sqrt();
                let after = ob.rule.bounce(&p.v, &normal, thermal_speed, &mut self.rng);
                let j: [f64; D] = std::array::from_fn(|k| m * (p.v[k] - after[k]));
                let energy = 0.5 * m * (dot(&p.v, &p.v) - dot(&after, &after));
                let torque = moment(&d, &j);
                let rec = &mut held.impulse;
                for (a, b) in rec.contact.iter_mut().zip(j) {
                    *a += b;
                }
                for (a, b) in rec.contact_torque.iter_mut().zip(torque) {
                    *a += b;
                }
                rec.hits += 1;
                rec.energy += energy;
                if self.measuring {
                    if let Some(layer) = self.wall_layer.as_mut() {
                        layer.add_wall(&d, &j, energy);
                    }
                }
                self.particles[i].v = after;
            }
        }
        self.book[i].traj += 1;
        self.schedule(i);
    }

    /// The reaction on the obstacle (which sources the potential) of the impulse m dv
    /// along axis k that a potential step gave particle i, now at its face.
    #[inline]
    pub(super) fn potential_reaction(&mut self, i: usize, k: usize, dv: f64) {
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
            if self.measuring {
                if let Some(layer) = self.wall_layer.as_mut() {
                    layer.add_reaction(&d, &j);
                }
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
                if let Some(layer) = self.wall_layer.as_mut() {
                    let p = &self.particles[i];
                    let d0 = self
                        .geo
                        .flight_separation(&layer.centre, &p.at(p.acc_t), &p.v, dt);
                    layer.add_flight(&d0, &p.v, dt, self.params.mass);
                }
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
    pub(super) fn across(&self, i: usize, face: Face, here: usize) -> (usize, usize) {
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
    pub(super) fn prefetch_crossing(
        &self,
        i: usize,
        here: usize,
        next: usize,
        k: usize,
        nc: usize,
    ) {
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
            if self.measuring && self.wall_layer.is_some() {
                let m = self.params.mass;
                let (vi, vj) = (self.particles[i].v, self.particles[j].v);
                let de_i = 0.5 * m * (dot(&vi, &vi) - dot(&pi.v, &pi.v));
                let de_j = 0.5 * m * (dot(&vj, &vj) - dot(&pj.v, &pj.v));
                let dp: [f64; D] = std::array::from_fn(|k| m * b * s[k]);
                let geo = self.geo;
                if let Some(layer) = self.wall_layer.as_mut() {
                    // the image of the pair's midpoint (a pair astride the half-box plane
                    // would otherwise be split between two images)
                    let d_i = geo.flight_separation(&layer.centre, &pi.r, &d, 1.0);
                    layer.add_collision(&d_i, &d, &dp, 0.5 * (de_j - de_i));
                }
            }
            if self.measuring && self.transfer_on {
                // the exchanged energy across the line of centres (the kick and the
                // dissipation, the pair's total change, stay local)
                let m = self.params.mass;
                let (vi, vj) = (self.particles[i].v, self.particles[j].v);
                let de_i = 0.5 * m * (dot(&vi, &vi) - dot(&pi.v, &pi.v));
                let de_j = 0.5 * m * (dot(&vj, &vj) - dot(&pj.v, &pj.v));
                let dp: [f64; D] = std::array::from_fn(|k| m * b * s[k]);
                self.transfer
                    .add(pi.r[0], &d, &dp, 0.5 * (de_j - de_i), self.geo.h);
            }
        }
        self.book[i].traj += 1;
        self.book[j].traj += 1;
        self.schedule(i);
        self.schedule(j);
    }
}
