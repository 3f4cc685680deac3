//! The gas layer around the held obstacle, measured exactly (issue 36): what the wall, the
//! potential and the gas between control spheres exchange, resolved in the polar angle.
//!
//! Geometry. Distances r and the polar angle theta are taken about the obstacle's centre,
//! theta from the last axis (z in 3D, y in 2D), in `n_theta` equal bins of theta over
//! [0, pi]; the local basis is e_r = d / r and e_theta = (cos theta e_r - e_axis) / sin theta
//! (in 3D (cos theta cos phi, cos theta sin phi, -sin theta)). The control spheres have the
//! radii `radii` (increasing, all beyond the obstacle's surface); radial bin b is the shell
//! between sphere b - 1 and sphere b (bin 0 from the surface to the first sphere).
//!
//! What is summed (all exact time integrals or sums of impulses, except where noted):
//! * `wall` per theta bin: the impulse the grains give the obstacle at contact, m (v - v'),
//!   along e_r and e_theta at the contact point and along the axis (exact: the bins'
//!   e_r, e_theta are not the contact's), the energy they give it, 1/2 m (v^2 - v'^2)
//!   (zero for the elastic rules), and the number of hits;
//! * `reaction` per radial bin (one more: beyond the last sphere): the reaction on the obstacle
//!   of the potential steps' impulses (Cartesian components), binned by where the grain was;
//! * `kinetic_flux` per sphere and theta bin: the momentum (e_r, e_theta) and kinetic energy
//!   the grains carry outward through the sphere, sum of +-(m v, m v^2 / 2) over the crossings
//!   of their straight flights (+ outward), the momentum along the axis, and the net number of outward crossings: the
//!   method of planes for the kinetic P.n and q.n;
//! * `collisional_flux` per sphere and theta bin: the momentum (e_r, e_theta) and exchanged
//!   energy the collisions whose line of centres crosses the sphere move outward (the impulse
//!   on the outer grain; the energy (dE_out - dE_in)/2, the rest being local sources), and
//!   the momentum along the axis, binned
//!   at the crossing point: the collisional P.n and q.n;
//! * `moments` per radial and theta bin inside the last sphere, kinetic time integrals (each
//!   flight split at the spheres, so every piece lies in one radial bin; its theta bin and
//!   basis are those of the piece's midpoint) of 1, m v_r, m v_theta, m v_r^2, m v_theta^2,
//!   m v_perp^2 (the rest of v^2: v_phi in 3D), m v_r v_theta, m v^2 v_r / 2, m v^2 v_theta / 2,
//!   then the collisional virial sums at the midpoint of the line of centres r (i to j) with
//!   the impulse dp on j: dp_r r_r, dp_theta r_theta, dp_perp . r_perp, dp_r r_theta, and the
//!   exchanged energy times r_r and r_theta. Divided by the bin's volume and the time, they
//!   are n, the momentum density, the kinetic stress and energy flux, and the collisional
//!   stress and heat flux (Irving-Kirkwood with the line collapsed onto its midpoint).

use crate::error::SetupError;
use crate::measure::dot;

/// The most control spheres (a flight crosses each at most twice: a fixed buffer suffices).
pub const MAX_SPHERES: usize = 64;
/// Quantities per theta bin of `wall`: impulse along e_r, e_theta and the axis, energy, hits.
pub const WALL: usize = 5;
/// Quantities per sphere and theta bin of `kinetic_flux`: momentum along e_r, e_theta and
/// the axis, energy, net outward crossings.
pub const KINETIC_FLUX: usize = 5;
/// Quantities per sphere and theta bin of `collisional_flux`: momentum along e_r, e_theta
/// and the axis, exchanged energy.
pub const COLLISIONAL_FLUX: usize = 4;
/// Kinetic time integrals per bin of `moments` (the first part of a bin's record).
pub const KINETIC_MOMENTS: usize = 9;
/// Quantities per bin of `moments`: the kinetic integrals, then the six collisional sums.
pub const MOMENTS: usize = KINETIC_MOMENTS + 6;

/// Position relative to the centre in the local frame: r, the theta bin, e_r, e_theta.
struct Local<const D: usize> {
    r: f64,
    bin: usize,
    e_r: [f64; D],
    e_theta: [f64; D],
}

/// The wall layer's configuration and sums (module docstring).
#[derive(Debug, Clone, PartialEq)]
pub struct WallLayer<const D: usize> {
    pub centre: [f64; D],
    /// the obstacle's surface (the closest approach of a grain centre)
    pub radius: f64,
    /// the control spheres' radii, increasing, all > radius
    pub radii: Vec<f64>,
    pub n_theta: usize,
    /// cos of the theta bins' inner edges, decreasing (binning by comparisons, no acos)
    cos_edges: Vec<f64>,
    /// n_theta x WALL
    pub wall: Vec<f64>,
    /// (radii + 1) x D
    pub reaction: Vec<f64>,
    /// radii x n_theta x KINETIC_FLUX
    pub kinetic_flux: Vec<f64>,
    /// radii x n_theta x COLLISIONAL_FLUX
    pub collisional_flux: Vec<f64>,
    /// radii x n_theta x MOMENTS (radial bin b inside sphere b)
    pub moments: Vec<f64>,
}

impl<const D: usize> WallLayer<D> {
    /// Empty sums for control spheres `radii` around an obstacle of `radius` at `centre`.
    pub fn new(
        centre: [f64; D],
        radius: f64,
        radii: &[f64],
        n_theta: usize,
    ) -> Result<Self, SetupError> {
        let bad = |why: String| Err(SetupError::bad("wall_layer", why));
        if radii.is_empty() || radii.len() > MAX_SPHERES {
            return bad(format!(
                "the wall layer needs 1 to {MAX_SPHERES} control spheres, got {}",
                radii.len()
            ));
        }
        if !radii.iter().all(|r| r.is_finite()) || radii[0] <= radius {
            return bad(format!(
                "the control spheres' radii must be finite and beyond the obstacle's surface {radius}, got {radii:?}"
            ));
        }
        if radii.windows(2).any(|w| w[1] <= w[0]) {
            return bad(format!(
                "the control spheres' radii must increase, got {radii:?}"
            ));
        }
        if !(1..=360).contains(&n_theta) {
            return bad(format!(
                "the wall layer's theta bins must number 1 to 360, got {n_theta}"
            ));
        }
        let s = radii.len();
        Ok(WallLayer {
            centre,
            radius,
            radii: radii.to_vec(),
            n_theta,
            cos_edges: (1..n_theta)
                .map(|k| (std::f64::consts::PI * k as f64 / n_theta as f64).cos())
                .collect(),
            wall: vec![0.0; n_theta * WALL],
            reaction: vec![0.0; (s + 1) * D],
            kinetic_flux: vec![0.0; s * n_theta * KINETIC_FLUX],
            collisional_flux: vec![0.0; s * n_theta * COLLISIONAL_FLUX],
            moments: vec![0.0; s * n_theta * MOMENTS],
        })
    }

    /// The sums, in the order of the fields (checkpoints store them so).
    fn arrays_mut(&mut self) -> [&mut Vec<f64>; 5] {
        [
            &mut self.wall,
            &mut self.reaction,
            &mut self.kinetic_flux,
            &mut self.collisional_flux,
            &mut self.moments,
        ]
    }

    /// The radial bin of distance r: the number of spheres at or inside r.
    #[inline]
    fn radial_bin(&self, r: f64) -> usize {
        self.radii.partition_point(|&c| c <= r)
    }

    /// The local frame at separation d from the centre.
    #[inline]
    fn local(&self, d: &[f64; D]) -> Local<D> {
        let r = dot(d, d).sqrt();
        let e_r: [f64; D] = std::array::from_fn(|k| d[k] / r);
        let cos = e_r[D - 1].clamp(-1.0, 1.0);
        let sin = (1.0 - cos * cos).sqrt();
        let e_theta: [f64; D] = if sin > 1e-12 {
            std::array::from_fn(|k| (cos * e_r[k] - if k == D - 1 { 1.0 } else { 0.0 }) / sin)
        } else {
            [0.0; D] // on the axis: a set of measure zero
        };
        let theta = cos.acos();
        let bin =
            ((theta / std::f64::consts::PI * self.n_theta as f64) as usize).min(self.n_theta - 1);
        Local {
            r,
            bin,
            e_r,
            e_theta,
        }
    }

    /// A contact at separation d: impulse `j` on the obstacle, `energy` given to it.
    #[inline]
    pub(crate) fn add_wall(&mut self, d: &[f64; D], j: &[f64; D], energy: f64) {
        let at = self.local(d);
        let w = &mut self.wall[at.bin * WALL..(at.bin + 1) * WALL];
        w[0] += dot(j, &at.e_r);
        w[1] += dot(j, &at.e_theta);
        w[2] += j[D - 1];
        w[3] += energy;
        w[4] += 1.0;
    }

    /// A potential step's reaction `j` on the obstacle, the grain at separation d.
    #[inline]
    pub(crate) fn add_reaction(&mut self, d: &[f64; D], j: &[f64; D]) {
        let b = self.radial_bin(dot(d, d).sqrt());
        for (a, x) in self.reaction[b * D..(b + 1) * D].iter_mut().zip(j) {
            *a += x;
        }
    }

    /// A straight flight from separation d0 with velocity v for time dt (grain mass m): its
    /// crossings of the spheres and its time integrals in the bins it passes.
    #[inline]
    pub(crate) fn add_flight(&mut self, d0: &[f64; D], v: &[f64; D], dt: f64, m: f64) {
        let last = self.radii[self.radii.len() - 1];
        let (rr0, vv, b) = (dot(d0, d0), dot(v, v), dot(d0, v));
        let speed = vv.sqrt();
        if rr0.sqrt() - speed * dt >= last || vv == 0.0 {
            if vv == 0.0 && rr0.sqrt() < last {
                self.add_piece(d0, v, dt, m); // at rest: one piece where it is
            }
            return; // beyond every sphere all along
        }
        // the distance's range over the flight: r^2(t) = rr0 + 2 b t + vv t^2
        let end: [f64; D] = std::array::from_fn(|k| d0[k] + v[k] * dt);
        let r_end = dot(&end, &end).sqrt();
        let t_min = -b / vv;
        let r_lo = if t_min > 0.0 && t_min < dt {
            (rr0 - b * b / vv).max(0.0).sqrt()
        } else {
            rr0.sqrt().min(r_end)
        };
        let r_hi = rr0.sqrt().max(r_end);
        let (first, stop) = (self.radial_bin(r_lo), self.radial_bin(r_hi));
        // the crossings in (0, dt]: (time, sphere, +1 outward / -1 inward)
        let mut hits = [(0.0f64, 0usize, 0.0f64); 2 * MAX_SPHERES];
        let mut count = 0;
        for c in first..stop.min(self.radii.len()) {
            let rc = self.radii[c];
            let disc = b * b - vv * (rr0 - rc * rc);
            if disc <= 0.0 {
                continue;
            }
            let sq = disc.sqrt();
            for (t, sign) in [((-b - sq) / vv, -1.0), ((-b + sq) / vv, 1.0)] {
                if t > 0.0 && t <= dt {
                    hits[count] = (t, c, sign);
                    count += 1;
                }
            }
        }
        let hits = &mut hits[..count];
        hits.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut t0 = 0.0;
        for &(t, c, sign) in hits.iter() {
            self.add_piece(&std::array::from_fn(|k| d0[k] + v[k] * t0), v, t - t0, m);
            let at = self.local(&std::array::from_fn(|k| d0[k] + v[k] * t));
            let f = &mut self.kinetic_flux[(c * self.n_theta + at.bin) * KINETIC_FLUX..]
                [..KINETIC_FLUX];
            f[0] += sign * m * dot(v, &at.e_r);
            f[1] += sign * m * dot(v, &at.e_theta);
            f[2] += sign * m * v[D - 1];
            f[3] += sign * 0.5 * m * vv;
            f[4] += sign;
            t0 = t;
        }
        self.add_piece(&std::array::from_fn(|k| d0[k] + v[k] * t0), v, dt - t0, m);
    }

    /// One piece of a flight inside one radial bin: its time integrals, in the theta bin and
    /// basis of its midpoint.
    #[inline]
    fn add_piece(&mut self, start: &[f64; D], v: &[f64; D], dt: f64, m: f64) {
        if dt <= 0.0 {
            return;
        }
        let mid: [f64; D] = std::array::from_fn(|k| start[k] + 0.5 * v[k] * dt);
        let at = self.local(&mid);
        let b = self.radial_bin(at.r);
        if b >= self.radii.len() {
            return;
        }
        let (vr, vt, vv) = (dot(v, &at.e_r), dot(v, &at.e_theta), dot(v, v));
        let md = m * dt;
        let q = &mut self.moments[(b * self.n_theta + at.bin) * MOMENTS..][..KINETIC_MOMENTS];
        q[0] += dt;
        q[1] += md * vr;
        q[2] += md * vt;
        q[3] += md * vr * vr;
        q[4] += md * vt * vt;
        q[5] += md * (vv - vr * vr - vt * vt);
        q[6] += md * vr * vt;
        q[7] += 0.5 * md * vv * vr;
        q[8] += 0.5 * md * vv * vt;
    }

    /// A collision: grain i at separation `d_i`, the line of centres `r` (i to j), the
    /// impulse `dp` on j, the exchanged energy (dE_j - dE_i)/2.
    #[inline]
    pub(crate) fn add_collision(
        &mut self,
        d_i: &[f64; D],
        r: &[f64; D],
        dp: &[f64; D],
        exchanged: f64,
    ) {
        let d_j: [f64; D] = std::array::from_fn(|k| d_i[k] + r[k]);
        let (ri, rj) = (dot(d_i, d_i).sqrt(), dot(&d_j, &d_j).sqrt());
        let (lo, hi) = if ri <= rj { (ri, rj) } else { (rj, ri) };
        let (first, stop) = (
            self.radial_bin(lo),
            self.radial_bin(hi).min(self.radii.len()),
        );
        if first < stop {
            // j outside: the outer grain gains dp and the exchanged energy; i outside: their
            // opposites
            let sign = if rj > ri { 1.0 } else { -1.0 };
            let (aa, bb) = (dot(r, r), dot(d_i, r));
            for c in first..stop {
                let rc = self.radii[c];
                let sq = (bb * bb - aa * (ri * ri - rc * rc)).max(0.0).sqrt();
                let s = (-bb + sign * sq) / aa;
                let at = self.local(&std::array::from_fn(|k| d_i[k] + s * r[k]));
                let f = &mut self.collisional_flux
                    [(c * self.n_theta + at.bin) * COLLISIONAL_FLUX..][..COLLISIONAL_FLUX];
                f[0] += sign * dot(dp, &at.e_r);
                f[1] += sign * dot(dp, &at.e_theta);
                f[2] += sign * dp[D - 1];
                f[3] += sign * exchanged;
            }
        }
        let mid: [f64; D] = std::array::from_fn(|k| d_i[k] + 0.5 * r[k]);
        let at = self.local(&mid);
        let b = self.radial_bin(at.r);
        if b >= self.radii.len() {
            return;
        }
        let (pr, pt, rr, rt) = (
            dot(dp, &at.e_r),
            dot(dp, &at.e_theta),
            dot(r, &at.e_r),
            dot(r, &at.e_theta),
        );
        let q = &mut self.moments[(b * self.n_theta + at.bin) * MOMENTS + KINETIC_MOMENTS..]
            [..MOMENTS - KINETIC_MOMENTS];
        q[0] += pr * rr;
        q[1] += pt * rt;
        q[2] += dot(dp, r) - pr * rr - pt * rt;
        q[3] += pr * rt;
        q[4] += exchanged * rr;
        q[5] += exchanged * rt;
    }

    /// Every sum in one flat list (the order of the fields), for checkpoints.
    pub(crate) fn sums(&self) -> impl ExactSizeIterator<Item = f64> + '_ {
        let all: Vec<f64> = [
            &self.wall,
            &self.reaction,
            &self.kinetic_flux,
            &self.collisional_flux,
            &self.moments,
        ]
        .into_iter()
        .flat_map(|v| v.iter().copied())
        .collect();
        all.into_iter()
    }

    /// Restore the sums `sums` listed; false if their number does not fit the configuration.
    pub(crate) fn set_sums(&mut self, sums: &[f64]) -> bool {
        let mut rest = sums;
        for v in self.arrays_mut() {
            if rest.len() < v.len() {
                return false;
            }
            let (head, tail) = rest.split_at(v.len());
            v.copy_from_slice(head);
            rest = tail;
        }
        rest.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer() -> WallLayer<3> {
        WallLayer::new([0.0; 3], 2.0, &[3.0, 4.0, 5.0], 4).unwrap()
    }

    #[test]
    fn a_flight_through_the_spheres_is_counted_at_each_crossing_and_split_into_pieces() {
        let mut w = layer();
        // along x at height z = 0.5 from x = -6 to 0 (each sphere crossed inward), then on to 6
        let (d0, v) = ([-6.0, 0.0, 0.5], [2.0, 0.0, 0.0]);
        let net = |w: &WallLayer<3>, c: usize| -> f64 {
            (0..4)
                .map(|t| w.kinetic_flux[(c * 4 + t) * KINETIC_FLUX + 4])
                .sum()
        };
        w.add_flight(&d0, &v, 3.0, 1.5);
        for c in 0..3 {
            assert_eq!(net(&w, c), -1.0);
        }
        w.add_flight(&[0.0, 0.0, 0.5], &v, 3.0, 1.5);
        for c in 0..3 {
            assert_eq!(net(&w, c), 0.0); // in and out
        }
        // the time spent inside sphere 1 (r < 4) but outside sphere 0 (r >= 3): chord lengths
        let chord = |rc: f64| 2.0 * (rc * rc - 0.25f64).sqrt();
        let in_bin1: f64 = (0..4).map(|t| w.moments[(4 + t) * MOMENTS]).sum();
        assert!((in_bin1 - (chord(4.0) - chord(3.0)) / 2.0).abs() < 1e-12);
        let inside_all: f64 = (0..12).map(|t| w.moments[t * MOMENTS]).sum();
        assert!((inside_all - chord(5.0) / 2.0).abs() < 1e-12);
        // inside sphere 0 (from the surface at 2 to 3) it moves at 2 along x: m v^2 dt = 1.5 * 4 * t
        let bin0: f64 = (0..4)
            .map(|t| {
                w.moments[t * MOMENTS + 3] + w.moments[t * MOMENTS + 4] + w.moments[t * MOMENTS + 5]
            })
            .sum();
        assert!((bin0 - 1.5 * 4.0 * chord(3.0) / 2.0).abs() < 1e-9);
    }

    #[test]
    fn an_outward_flight_carries_its_momentum_out_through_the_sphere_along_e_r() {
        let mut w = layer();
        w.add_flight(&[0.0, 0.0, 3.5], &[0.0, 0.0, 1.0], 1.0, 2.0); // up the axis, through r = 4
        let bin = 0; // theta = 0
        let f = &w.kinetic_flux[(4 + bin) * KINETIC_FLUX..][..KINETIC_FLUX];
        assert_eq!(f, &[2.0, 0.0, 2.0, 1.0, 1.0]);
        let mut w = layer();
        w.add_flight(&[0.0, 0.0, 4.5], &[0.0, 0.0, -1.0], 1.0, 2.0); // inward: minus what it carries in
        let f = &w.kinetic_flux[(4 + bin) * KINETIC_FLUX..][..KINETIC_FLUX];
        assert_eq!(f, &[2.0, 0.0, 2.0, -1.0, -1.0]);
    }

    #[test]
    fn a_collision_across_a_sphere_moves_the_outer_grains_impulse_outward() {
        let mut w = layer();
        // i at r = 2.8 on the equator (theta = pi/2: bin 1 or 2 of 4), j at r = 3.6 outward
        let (d_i, r, dp) = ([2.8, 0.0, 0.0], [0.8, 0.0, 0.0], [0.7, 0.0, 0.0]);
        w.add_collision(&d_i, &r, &dp, 0.25);
        let total = |k: usize| -> f64 {
            (0..4)
                .map(|t| w.collisional_flux[t * COLLISIONAL_FLUX + k])
                .sum()
        };
        assert!((total(0) - 0.7).abs() < 1e-12 && (total(3) - 0.25).abs() < 1e-12);
        // the same collision seen from j (i and j swapped): the same flux
        let mut u = layer();
        u.add_collision(
            &[3.6, 0.0, 0.0],
            &[-0.8, 0.0, 0.0],
            &[-0.7, 0.0, 0.0],
            -0.25,
        );
        assert_eq!(u.collisional_flux, w.collisional_flux);
        // its virial at the midpoint r = 3.2 (bin 1): dp_r r_r = 0.56
        let virial: f64 = (0..4)
            .map(|t| w.moments[(4 + t) * MOMENTS + KINETIC_MOMENTS])
            .sum();
        assert!((virial - 0.56).abs() < 1e-12);
    }

    #[test]
    fn the_wall_layer_checks_its_spheres_and_keeps_its_sums_through_a_round_trip() {
        assert!(WallLayer::<3>::new([0.0; 3], 2.0, &[], 4).is_err());
        assert!(WallLayer::<3>::new([0.0; 3], 2.0, &[2.0, 3.0], 4).is_err());
        assert!(WallLayer::<3>::new([0.0; 3], 2.0, &[3.0, 2.5], 4).is_err());
        assert!(WallLayer::<3>::new([0.0; 3], 2.0, &[3.0], 0).is_err());
        let mut w = layer();
        w.add_flight(&[-6.0, 0.0, 0.5], &[2.0, 0.0, 0.1], 6.0, 1.0);
        w.add_wall(&[0.0, 2.0, 0.0], &[0.0, -1.0, 0.0], 0.0);
        w.add_reaction(&[0.0, 0.0, 4.5], &[0.0, 0.0, 0.3]);
        assert_eq!(w.reaction[2 * 3 + 2], 0.3);
        assert_eq!(w.wall[2 * WALL + 4], 1.0); // theta = pi/2: bin 2 of 4
        let sums: Vec<f64> = w.sums().collect();
        let mut u = layer();
        assert!(u.set_sums(&sums));
        assert_eq!(u, w);
        assert!(!u.set_sums(&sums[1..]));
    }
}
