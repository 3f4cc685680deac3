//! Measurements: event counts and the exact per-cell time integrals (count, momentum,
//! kinetic energy) with their block statistics.

/// Event counts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counts {
    pub collisions: u64,
    pub crossings: u64,
    pub reflections: u64,
    pub stale: u64,
}

/// Per-cell exact time integrals (flat, axis 0 = x).
#[derive(Debug, Clone, PartialEq)]
pub struct Accumulators {
    /// total measured time
    pub time: f64,
    pub count: Vec<f64>,
    pub px: Vec<f64>,
    pub py: Vec<f64>,
    pub kinetic: Vec<f64>,
    /// sums over completed blocks of the block means, and of their squares
    pub blocks: u64,
    pub block_sum: [Vec<f64>; 4],
    pub block_sq: [Vec<f64>; 4],
    /// global velocity moments: time integrals of sum_i |v_i|^2 and |v_i|^4
    pub v2: f64,
    pub v4: f64,
}

impl Accumulators {
    pub(crate) fn new(n: usize) -> Self {
        let z = || vec![0.0; n];
        Accumulators {
            time: 0.0,
            count: z(),
            px: z(),
            py: z(),
            kinetic: z(),
            blocks: 0,
            block_sum: [z(), z(), z(), z()],
            block_sq: [z(), z(), z(), z()],
            v2: 0.0,
            v4: 0.0,
        }
    }
}

/// Add one constant-velocity segment of length dt in cell c to the per-cell integrals
/// (count, px, py, kinetic energy); returns the contributions (dt v^2, dt v^4).
#[inline(always)]
pub(crate) fn add_segment(
    block: &mut [[f64; 4]],
    c: usize,
    vx: f64,
    vy: f64,
    dt: f64,
    mass: f64,
) -> (f64, f64) {
    let v2 = vx * vx + vy * vy;
    let b = &mut block[c];
    b[0] += dt;
    b[1] += dt * vx;
    b[2] += dt * vy;
    b[3] += dt * 0.5 * mass * v2;
    (dt * v2, dt * v2 * v2)
}
