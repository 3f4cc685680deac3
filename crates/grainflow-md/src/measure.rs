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
    /// block means and of their squares. Blocks all have the configured length, so the
    /// sum of the means is the completed-block total over the block length: the running
    /// engine stores only the squares (a third less memory per cell) and `block_sum` is
    /// filled in by `Simulation::measured` (it is empty in the engine's own state).
    pub blocks: u64,
    pub block_sum: Vec<Vec<f64>>,
    pub block_sq: Vec<Vec<f64>>,
    /// global velocity moments: time integrals of sum_i |v_i|^2 and |v_i|^4
    pub v2: f64,
    pub v4: f64,
}

impl<const D: usize> Accumulators<D> {
    /// Number of per-cell quantities: count, D momenta, kinetic energy.
    pub const QUANTITIES: usize = D + 2;

    /// The engine's running state: zero totals and squares, no stored block sums.
    pub(crate) fn new(cells: usize) -> Self {
        let z = || vec![0.0; cells];
        Accumulators {
            time: 0.0,
            count: z(),
            momentum: std::array::from_fn(|_| z()),
            kinetic: z(),
            blocks: 0,
            block_sum: (0..Self::QUANTITIES).map(|_| Vec::new()).collect(),
            block_sq: (0..Self::QUANTITIES).map(|_| z()).collect(),
            v2: 0.0,
            v4: 0.0,
        }
    }

    /// The block sums from the completed-block totals (call before adding the open block):
    /// sum_b I_b / tau = total / tau, with tau the common block length (time / blocks).
    pub(crate) fn derive_block_sums(&mut self) {
        let tau = self.time / self.blocks as f64;
        self.block_sum = (0..Self::QUANTITIES)
            .map(|q| {
                if self.blocks == 0 {
                    vec![0.0; self.quantity(q).len()]
                } else {
                    self.quantity(q).iter().map(|v| v / tau).collect()
                }
            })
            .collect();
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
