//! Measurements: event counts and the exact per-cell time integrals (count, momentum
//! per axis, kinetic energy) with their block statistics.

/// Event counts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counts {
    pub collisions: u64,
    pub crossings: u64,
    pub reflections: u64,
    pub stale: u64,
}

/// Per-cell exact time integrals (flat, axis 0 = x, C order).
///
/// The per-cell quantities are numbered q = 0 (count), 1 ..= D (momentum along
/// axis q - 1, per unit mass) and D + 1 (kinetic energy): `block_sum[q]` and
/// `block_sq[q]` follow that numbering.
#[derive(Debug, Clone, PartialEq)]
pub struct Accumulators<const D: usize> {
    /// total measured time
    pub time: f64,
    pub count: Vec<f64>,
    /// time integral of the summed velocity along each axis
    pub momentum: [Vec<f64>; D],
    pub kinetic: Vec<f64>,
    /// number of completed blocks, and per quantity (D + 2) the sums over them of the
    /// block means and of their squares (what the error bars are computed from). Both are
    /// filled in by `Simulation::measured`; the running engine keeps neither (they are
    /// empty in its own state) but `block_m2`, from which they follow with the totals.
    pub blocks: u64,
    pub block_sum: Vec<Vec<f64>>,
    pub block_sq: Vec<Vec<f64>>,
    /// The engine's state: per quantity, the sum over completed blocks of the squared
    /// deviations of the block means from their running mean (Welford's M2), in f32.
    /// Why this and not sums of means and squares in f64: the blocks all have one length,
    /// so the sum of the means is the total over that length, and the spread of the means
    /// is well conditioned (no cancellation), so single precision is enough: each block
    /// adds a rounding of 6e-8 of the spread (1.6e-7 measured after six blocks; at most
    /// 6e-4 after 1e4 blocks, whose error bars are themselves uncertain by 0.7 %), for
    /// 92 instead of 140 bytes per 2D cell (a box of 1e6 disks fits in 4 GB). Empty in
    /// what `measured` returns.
    pub(crate) block_m2: Vec<Vec<f32>>,
    /// global velocity moments: time integrals of sum_i |v_i|^2 and |v_i|^4
    pub v2: f64,
    pub v4: f64,
}

impl<const D: usize> Accumulators<D> {
    /// Number of per-cell quantities: count, D momenta, kinetic energy.
    pub const QUANTITIES: usize = D + 2;

    /// The engine's running state: zero totals and spreads, no block sums or squares.
    pub(crate) fn new(cells: usize) -> Self {
        let z = || vec![0.0; cells];
        Accumulators {
            time: 0.0,
            count: z(),
            momentum: std::array::from_fn(|_| z()),
            kinetic: z(),
            blocks: 0,
            block_sum: (0..Self::QUANTITIES).map(|_| Vec::new()).collect(),
            block_sq: (0..Self::QUANTITIES).map(|_| Vec::new()).collect(),
            block_m2: (0..Self::QUANTITIES).map(|_| vec![0.0f32; cells]).collect(),
            v2: 0.0,
            v4: 0.0,
        }
    }

    /// Add a closed block (per cell, the D + 2 integrals `open`, interleaved) of length
    /// `span`: onto the totals, and its means onto the spread (Welford: M2 += (m - mean
    /// before) (m - mean after), the running means being total / time).
    pub(crate) fn close_block(&mut self, open: &[f64], span: f64) {
        let q_count = Self::QUANTITIES;
        let before = if self.time > 0.0 {
            1.0 / self.time
        } else {
            0.0
        };
        let after = 1.0 / (self.time + span);
        for q in 0..q_count {
            let (total, m2) = match q {
                0 => (&mut self.count, &mut self.block_m2[0]),
                q if q <= D => (&mut self.momentum[q - 1], &mut self.block_m2[q]),
                _ => (&mut self.kinetic, &mut self.block_m2[q]),
            };
            for ((t, s), v) in total
                .iter_mut()
                .zip(m2.iter_mut())
                .zip(open.iter().skip(q).step_by(q_count))
            {
                let mean = v / span;
                let old = *t * before;
                *t += v;
                *s += ((mean - old) * (mean - *t * after)) as f32;
            }
        }
        self.time += span;
        self.blocks += 1;
    }

    /// The block sums and squares from the completed-block totals and spreads (call
    /// before adding the open block): with tau = time / blocks the common block length,
    /// sum_b m_b = total / tau and sum_b m_b^2 = M2 + blocks (total / time)^2; the
    /// spreads are then dropped.
    pub(crate) fn derive_block_sums(&mut self) {
        let b = self.blocks as f64;
        let (tau, time) = (self.time / b, self.time);
        let m2 = std::mem::take(&mut self.block_m2);
        let (sums, squares): (Vec<Vec<f64>>, Vec<Vec<f64>>) = m2
            .iter()
            .enumerate()
            .map(|(q, spread)| {
                let total = self.quantity(q);
                if self.blocks == 0 {
                    return (vec![0.0; total.len()], vec![0.0; total.len()]);
                }
                let sums = total.iter().map(|v| v / tau).collect();
                let squares = total
                    .iter()
                    .zip(spread)
                    .map(|(v, &s)| s as f64 + b * (v / time) * (v / time))
                    .collect();
                (sums, squares)
            })
            .unzip();
        self.block_sum = sums;
        self.block_sq = squares;
    }

    /// The spread M2 from stored sums of block means and of their squares (checkpoint
    /// formats up to 5): M2 = sum m^2 - (sum m)^2 / blocks.
    pub(crate) fn spread_from_sums(blocks: u64, sums: &[f64], squares: &[f64]) -> Vec<f32> {
        let b = blocks.max(1) as f64;
        sums.iter()
            .zip(squares)
            .map(|(s, q)| (q - s * s / b).max(0.0) as f32)
            .collect()
    }

    /// Heap bytes held by the per-cell arrays.
    pub fn bytes(&self) -> usize {
        let f64s: usize = (0..Self::QUANTITIES)
            .map(|q| {
                self.quantity(q).len() + self.block_sum[q].capacity() + self.block_sq[q].capacity()
            })
            .sum();
        let f32s: usize = self.block_m2.iter().map(Vec::capacity).sum();
        f64s * std::mem::size_of::<f64>() + f32s * std::mem::size_of::<f32>()
    }

    /// The per-cell total of quantity q (numbering as above).
    pub fn quantity_mut(&mut self, q: usize) -> &mut Vec<f64> {
        match q {
            0 => &mut self.count,
            q if q <= D => &mut self.momentum[q - 1],
            _ => &mut self.kinetic,
        }
    }

    /// The per-cell total of quantity q (numbering as above).
    pub fn quantity(&self, q: usize) -> &[f64] {
        match q {
            0 => &self.count,
            q if q <= D => &self.momentum[q - 1],
            _ => &self.kinetic,
        }
    }
}

/// Sum of squares, folded from the first term (for D = 2 exactly `v0 v0 + v1 v1`).
#[inline(always)]
pub(crate) fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    let mut s = a[0] * b[0];
    for k in 1..D {
        s += a[k] * b[k];
    }
    s
}

/// Add one constant-velocity segment of length dt in cell c to the open block's
/// per-cell integrals (stored interleaved, D + 2 values per cell so that one segment
/// touches one cache line); returns the contributions (dt v^2, dt v^4).
#[inline(always)]
pub(crate) fn add_segment<const D: usize>(
    block: &mut [f64],
    c: usize,
    v: &[f64; D],
    dt: f64,
    mass: f64,
) -> (f64, f64) {
    let v2 = dot(v, v);
    let stride = D + 2;
    let b = &mut block[c * stride..(c + 1) * stride];
    b[0] += dt;
    for k in 0..D {
        b[1 + k] += dt * v[k];
    }
    b[D + 1] += dt * 0.5 * mass * v2;
    segment_moments(v2, dt)
}

/// A constant-velocity segment's contributions (dt v^2, dt v^4) to the time integrals of
/// the velocity moments (the kurtosis a2), from its v^2.
#[inline(always)]
pub(crate) fn segment_moments(v2: f64, dt: f64) -> (f64, f64) {
    (dt * v2, dt * v2 * v2)
}

/// A zeroed array of f64 whose first element sits on a 64-byte (cache-line) boundary, so
/// that the per-cell records of the open block (D + 2 values: 32 bytes in 2D) never
/// straddle two cache lines; it derefs to `[f64]`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CacheAligned {
    lines: Vec<Line>,
    len: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
struct Line([f64; 8]);

impl CacheAligned {
    pub(crate) fn zeros(len: usize) -> Self {
        CacheAligned {
            lines: crate::memory::filled(len.div_ceil(8), Line([0.0; 8])),
            len,
        }
    }

    /// Heap bytes held.
    pub(crate) fn bytes(&self) -> usize {
        self.lines.capacity() * std::mem::size_of::<Line>()
    }
}

impl std::ops::Deref for CacheAligned {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        // SAFETY: Line is repr(C) around [f64; 8], so the lines are 8 len-covering runs of
        // f64 laid end to end; len <= 8 * lines.len()
        unsafe { std::slice::from_raw_parts(self.lines.as_ptr().cast::<f64>(), self.len) }
    }
}

impl std::ops::DerefMut for CacheAligned {
    fn deref_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `deref`, with the unique borrow of `lines`
        unsafe { std::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast::<f64>(), self.len) }
    }
}

/// The collisional transfer of momentum and energy along axis 0 (the Irving-Kirkwood
/// line-of-centres sums), per slab of cells normal to axis 0: over every collision while
/// measuring, with r = r_j - r_i the line of centres, dp the impulse on j and dE_i, dE_j the
/// energy changes, `stress[a]` sums dp^a r^a w and `heat` sums (dE_j - dE_i)/2 r^0 w, where w
/// is the fraction of the line's extent along axis 0 inside the slab (w = 1 in the slab of the
/// midpoint when the line is normal to the axis). Divided by the slab's volume and the
/// measured time, they are the collisional normal stresses P_c^aa and the collisional heat
/// flux q_c along axis 0 (the exchanged half of the energy: the kicks and the dissipation,
/// (dE_i + dE_j)/2, are local sources, not flux).
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer<const D: usize> {
    pub stress: [Vec<f64>; D],
    pub heat: Vec<f64>,
}

impl<const D: usize> Transfer<D> {
    pub(crate) fn new(slabs: usize) -> Self {
        Transfer {
            stress: std::array::from_fn(|_| vec![0.0; slabs]),
            heat: vec![0.0; slabs],
        }
    }

    /// Add one collision: i at `x_i` along axis 0, `r` from i to j, impulse `dp` on j, the
    /// exchanged energy `exchanged` = (dE_j - dE_i)/2; slabs of width `h`, periodic.
    #[inline]
    pub(crate) fn add(&mut self, x_i: f64, r: &[f64; D], dp: &[f64; D], exchanged: f64, h: f64) {
        let slabs = self.heat.len() as i64;
        let (a, b) = (x_i, x_i + r[0]);
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        let first = (lo / h).floor() as i64;
        let last = (hi / h).floor() as i64;
        for s in first..=last {
            let w = if last == first {
                1.0
            } else {
                let (from, to) = ((s as f64 * h).max(lo), ((s + 1) as f64 * h).min(hi));
                (to - from) / (hi - lo)
            };
            let slab = s.rem_euclid(slabs) as usize;
            for k in 0..D {
                self.stress[k][slab] += dp[k] * r[k] * w;
            }
            self.heat[slab] += exchanged * r[0] * w;
        }
    }
}

#[cfg(test)]
mod transfer_tests {
    use super::Transfer;

    #[test]
    fn a_collision_is_shared_among_the_slabs_its_line_crosses() {
        // slabs of width 1 in a periodic box of 5: a line from x = 4.6 to 5.4 (wrapping) puts
        // half in slab 4 and half in slab 0; a line normal to x goes whole into its slab
        let mut t: Transfer<2> = Transfer::new(5);
        t.add(4.6, &[0.8, 0.6], &[2.0, 1.5], 0.25, 1.0);
        assert!((t.stress[0][4] - 0.8).abs() < 1e-12 && (t.stress[0][0] - 0.8).abs() < 1e-12);
        assert!((t.stress[1][4] - 0.45).abs() < 1e-12 && (t.heat[0] - 0.1).abs() < 1e-12);
        let total: f64 = t.stress[0].iter().sum();
        assert!((total - 2.0 * 0.8).abs() < 1e-12); // the weights sum to 1
        let mut u: Transfer<3> = Transfer::new(4);
        u.add(2.3, &[0.0, 1.0, 0.0], &[0.0, 3.0, 0.0], -0.5, 1.0);
        assert_eq!(u.stress[1][2], 3.0);
        assert_eq!(u.heat[2], 0.0); // no extent along x: no flux along x
                                    // a line to the left is the same line: the same sums
        let mut v: Transfer<2> = Transfer::new(5);
        v.add(0.4 + 5.0, &[-0.8, -0.6], &[-2.0, -1.5], -0.25, 1.0);
        for (a, b) in v.stress[0].iter().zip(&t.stress[0]) {
            assert!((a - b).abs() < 1e-12);
        }
    }
}
