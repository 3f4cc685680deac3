//! Cubic-cell grid on a periodic box in D dimensions and the piecewise-constant
//! potential living on it.
//!
//! Conventions (shared/design/conventions.md): origin at the box corner,
//! cell (i, j, ...) covers [i h, (i+1) h) x [j h, (j+1) h) x ..., its centre is
//! ((i + 1/2) h, (j + 1/2) h, ...); per-cell arrays are stored with axis 0 = x in
//! C order, i.e. the flat index of cell (i, j) is `i * ny + j` and of cell (i, j, k)
//! is `(i * ny + j) * nz + k`, so they map onto numpy arrays without copies or
//! transposes.

use std::fmt;

/// Why a grid or a potential could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum GridError {
    /// A length or the cell size is not a finite positive number.
    NonPositive { name: &'static str, value: f64 },
    /// The cell side is smaller than the particle diameter: a particle could then
    /// interact with particles beyond the neighbouring cells.
    CellSmallerThanDiameter { cell_size: f64, diameter: f64 },
    /// The cell side does not divide a box length.
    NotDivisible {
        name: &'static str,
        length: f64,
        cell_size: f64,
    },
    /// The number of potential values does not match the number of cells.
    WrongLength { expected: usize, got: usize },
    /// A potential value is NaN or infinite.
    NonFinite { index: usize, value: f64 },
}

impl fmt::Display for GridError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GridError::NonPositive { name, value } => {
                write!(f, "{name} must be a finite positive number, got {value}")
            }
            GridError::CellSmallerThanDiameter {
                cell_size,
                diameter,
            } => write!(
                f,
                "cell_size = {cell_size} is smaller than the particle diameter {diameter}; \
                 cells double as the neighbour grid and must be at least one diameter wide"
            ),
            GridError::NotDivisible {
                name,
                length,
                cell_size,
            } => write!(
                f,
                "cell_size = {cell_size} does not divide {name} = {length} \
                 (the cell grid must tile the periodic box exactly)"
            ),
            GridError::WrongLength { expected, got } => write!(
                f,
                "potential has {got} cell values, the grid has {expected} cells"
            ),
            GridError::NonFinite { index, value } => {
                write!(f, "potential value of cell {index} is not finite: {value}")
            }
        }
    }
}

impl std::error::Error for GridError {}

/// A face of a cell: the axis of its outward normal and whether the normal points
/// along +axis. Its `code` (2 axis for +, 2 axis + 1 for -) is what the event
/// calendar stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face {
    axis: u8,
    positive: bool,
}

impl Face {
    /// Normal -x.
    pub const WEST: Face = Face::new(0, false);
    /// Normal +x.
    pub const EAST: Face = Face::new(0, true);
    /// Normal -y.
    pub const SOUTH: Face = Face::new(1, false);
    /// Normal +y.
    pub const NORTH: Face = Face::new(1, true);
    /// Normal -z.
    pub const BOTTOM: Face = Face::new(2, false);
    /// Normal +z.
    pub const TOP: Face = Face::new(2, true);

    pub const fn new(axis: usize, positive: bool) -> Face {
        Face {
            axis: axis as u8,
            positive,
        }
    }
    #[inline(always)]
    pub fn axis(self) -> usize {
        self.axis as usize
    }
    #[inline(always)]
    pub fn is_positive(self) -> bool {
        self.positive
    }
    /// 2 axis (+ 1 if the normal points along -axis).
    #[inline(always)]
    pub fn code(self) -> u32 {
        2 * self.axis as u32 + (!self.positive) as u32
    }
    #[inline(always)]
    pub fn from_code(code: u32) -> Face {
        Face {
            axis: (code / 2) as u8,
            positive: code.is_multiple_of(2),
        }
    }
    /// The same face seen from the neighbouring cell.
    pub fn opposite(self) -> Face {
        Face {
            axis: self.axis,
            positive: !self.positive,
        }
    }
}

const AXIS_NAMES: [&str; 3] = ["lx", "ly", "lz"];

/// A periodic box tiled by cubic cells of side `h`: `shape[k]` cells along axis k.
#[derive(Debug, Clone, PartialEq)]
pub struct CellGrid<const D: usize> {
    lengths: [f64; D],
    h: f64,
    shape: [usize; D],
}

/// Relative tolerance with which `L / h` must be an integer.
const DIVISIBILITY_TOL: f64 = 1e-9;

fn check_positive(name: &'static str, value: f64) -> Result<(), GridError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(GridError::NonPositive { name, value })
    }
}

fn cells_along(name: &'static str, length: f64, h: f64) -> Result<usize, GridError> {
    let ratio = length / h;
    let n = ratio.round();
    if n < 1.0 || (ratio - n).abs() > DIVISIBILITY_TOL * ratio.max(1.0) {
        return Err(GridError::NotDivisible {
            name,
            length,
            cell_size: h,
        });
    }
    Ok(n as usize)
}

impl<const D: usize> CellGrid<D> {
    /// Build the grid of a box with the given side `lengths` and cells of side
    /// `cell_size`, for particles of the given `diameter` (cells must be at least that wide).
    pub fn new(lengths: [f64; D], cell_size: f64, diameter: f64) -> Result<Self, GridError> {
        assert!(
            (1..=3).contains(&D),
            "grids exist in one to three dimensions"
        );
        for (k, &l) in lengths.iter().enumerate() {
            check_positive(AXIS_NAMES[k], l)?;
        }
        check_positive("cell_size", cell_size)?;
        check_positive("diameter", diameter)?;
        if cell_size < diameter * (1.0 - DIVISIBILITY_TOL) {
            return Err(GridError::CellSmallerThanDiameter {
                cell_size,
                diameter,
            });
        }
        let mut shape = [0usize; D];
        for k in 0..D {
            shape[k] = cells_along(AXIS_NAMES[k], lengths[k], cell_size)?;
        }
        Ok(CellGrid {
            lengths,
            h: cell_size,
            shape,
        })
    }

    pub fn lengths(&self) -> [f64; D] {
        self.lengths
    }
    pub fn cell_size(&self) -> f64 {
        self.h
    }
    pub fn shape(&self) -> [usize; D] {
        self.shape
    }
    pub fn n_cells(&self) -> usize {
        self.shape.iter().product()
    }

    /// Distance in the flat index between neighbours along each axis (C order).
    pub fn strides(&self) -> [usize; D] {
        let mut s = [1usize; D];
        for k in (0..D.saturating_sub(1)).rev() {
            s[k] = s[k + 1] * self.shape[k + 1];
        }
        s
    }

    /// Flat index (axis 0 = x, C order) of the cell with these coordinates.
    #[inline]
    pub fn flat(&self, index: [usize; D]) -> usize {
        index.iter().zip(&self.shape).fold(0, |f, (&i, &n)| {
            debug_assert!(i < n);
            f * n + i
        })
    }

    /// Cell coordinates of a flat index.
    pub fn unflat(&self, mut flat: usize) -> [usize; D] {
        let mut index = [0usize; D];
        for k in (0..D).rev() {
            index[k] = flat % self.shape[k];
            flat /= self.shape[k];
        }
        index
    }

    /// Centre of the cell.
    #[inline]
    pub fn centre(&self, index: [usize; D]) -> [f64; D] {
        let mut c = [0.0; D];
        for k in 0..D {
            c[k] = (index[k] as f64 + 0.5) * self.h;
        }
        c
    }

    /// Cell containing the point, after wrapping it into the box.
    #[inline]
    pub fn cell_of(&self, point: [f64; D]) -> [usize; D] {
        let mut index = [0usize; D];
        for k in 0..D {
            let w = point[k].rem_euclid(self.lengths[k]);
            // `min` guards the round-off case x = L - tiny that rounds to n.
            index[k] = ((w / self.h) as usize).min(self.shape[k] - 1);
        }
        index
    }

    /// The periodic neighbour of a cell across `face`.
    #[inline]
    pub fn neighbour(&self, index: [usize; D], face: Face) -> [usize; D] {
        let (k, n) = (face.axis(), self.shape[face.axis()]);
        let mut out = index;
        out[k] = if face.is_positive() {
            (index[k] + 1) % n
        } else {
            (index[k] + n - 1) % n
        };
        out
    }
}

/// Piecewise-constant potential energy on a `CellGrid`.
#[derive(Debug, Clone, PartialEq)]
pub struct CellPotential<const D: usize> {
    grid: CellGrid<D>,
    values: Vec<f64>,
}

impl<const D: usize> CellPotential<D> {
    /// Potential whose value in each cell is `w(centre)`, exactly as in the paper's
    /// simulations.
    pub fn from_fn<F: Fn([f64; D]) -> f64>(grid: CellGrid<D>, w: F) -> Result<Self, GridError> {
        let values = (0..grid.n_cells())
            .map(|c| w(grid.centre(grid.unflat(c))))
            .collect();
        Self::from_values(grid, values)
    }

    /// Potential from given cell values (flat, axis 0 = x, C order).
    pub fn from_values(grid: CellGrid<D>, values: Vec<f64>) -> Result<Self, GridError> {
        if values.len() != grid.n_cells() {
            return Err(GridError::WrongLength {
                expected: grid.n_cells(),
                got: values.len(),
            });
        }
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(GridError::NonFinite { index, value });
        }
        // the crossing reads it at random cells every event: on huge pages (memory.rs)
        let values = crate::memory::copied(&values);
        Ok(CellPotential { grid, values })
    }

    pub fn grid(&self) -> &CellGrid<D> {
        &self.grid
    }
    pub fn values(&self) -> &[f64] {
        &self.values
    }
    #[inline]
    pub fn value(&self, index: [usize; D]) -> f64 {
        self.values[self.grid.flat(index)]
    }

    /// Potential step dU = W(neighbour) - W(cell) met by a particle leaving the cell
    /// through `face`.
    #[inline]
    pub fn step(&self, index: [usize; D], face: Face) -> f64 {
        self.value(self.grid.neighbour(index, face)) - self.value(index)
    }
}

/// Outcome of a disk reaching a cell face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Crossing {
    /// The disk passes into the neighbouring cell with this normal speed
    /// (same sign as the incoming one).
    Crossed { normal_velocity: f64 },
    /// The disk bounces back: its normal velocity is reversed.
    Reflected { normal_velocity: f64 },
}

/// Crossing rule at a potential step `du` (energy), for a disk of `mass`
/// arriving with normal velocity `vn` (the component along the outward normal,
/// any sign convention: only |vn| matters and the sign is kept on crossing).
///
/// If m vn^2 / 2 > du the disk crosses with |vn'| = sqrt(vn^2 - 2 du / m),
/// otherwise it is reflected with vn' = -vn. The tangential velocity is
/// untouched, so kinetic + potential energy is conserved exactly (up to the
/// one rounding of the square root). A step exactly equal to the kinetic
/// energy reflects: crossing would leave the disk at rest on the face, where
/// the next event time is undefined.
#[inline]
pub fn barrier_crossing(vn: f64, du: f64, mass: f64) -> Crossing {
    let vn2_new = vn * vn - 2.0 * du / mass;
    if vn2_new > 0.0 {
        Crossing::Crossed {
            normal_velocity: vn2_new.sqrt().copysign(vn),
        }
    } else {
        Crossing::Reflected {
            normal_velocity: -vn,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_shape_and_centres_follow_conventions() {
        let g = CellGrid::new([12.0, 6.0], 1.5, 1.0).unwrap();
        assert_eq!(g.shape(), [8, 4]);
        assert_eq!(g.centre([0, 0]), [0.75, 0.75]);
        assert_eq!(g.centre([7, 3]), [11.25, 5.25]);
        assert_eq!(g.flat([2, 3]), 2 * 4 + 3);
        assert_eq!(g.strides(), [4, 1]);
        let g3 = CellGrid::new([4.0, 3.0, 5.0], 1.0, 1.0).unwrap();
        assert_eq!(g3.shape(), [4, 3, 5]);
        assert_eq!(g3.flat([2, 1, 4]), (2 * 3 + 1) * 5 + 4);
        assert_eq!(g3.strides(), [15, 5, 1]);
        for c in 0..g3.n_cells() {
            assert_eq!(g3.flat(g3.unflat(c)), c);
        }
    }

    #[test]
    fn rejects_bad_grids() {
        assert!(matches!(
            CellGrid::new([10.0, 6.0], 1.5, 1.0),
            Err(GridError::NotDivisible { name: "lx", .. })
        ));
        assert!(matches!(
            CellGrid::new([10.0, 6.0, 7.0], 2.0, 1.0),
            Err(GridError::NotDivisible { name: "lz", .. })
        ));
        assert!(matches!(
            CellGrid::new([10.0, 6.0], 0.5, 1.0),
            Err(GridError::CellSmallerThanDiameter { .. })
        ));
        assert!(matches!(
            CellGrid::new([-1.0, 6.0], 1.0, 1.0),
            Err(GridError::NonPositive { name: "lx", .. })
        ));
        assert!(matches!(
            CellGrid::new([f64::NAN, 6.0], 1.0, 1.0),
            Err(GridError::NonPositive { .. })
        ));
    }

    #[test]
    fn cell_of_wraps_periodically_and_is_consistent_with_centres() {
        let g = CellGrid::new([5.0, 3.0], 1.0, 1.0).unwrap();
        for i in 0..5 {
            for j in 0..3 {
                let [x, y] = g.centre([i, j]);
                assert_eq!(g.cell_of([x, y]), [i, j]);
                assert_eq!(g.cell_of([x + 5.0, y - 3.0]), [i, j]);
            }
        }
        // Round-off just below the box edge must not give an index out of range.
        let below = |v: f64| f64::from_bits(v.to_bits() - 1);
        assert_eq!(g.cell_of([below(5.0), below(3.0)]), [4, 2]);
        assert_eq!(g.cell_of([-1e-300, 0.0])[0], 4);
        let g3 = CellGrid::new([4.0, 3.0, 2.0], 1.0, 1.0).unwrap();
        assert_eq!(g3.cell_of([-0.5, 3.5, 1.5]), [3, 0, 1]);
    }

    #[test]
    fn neighbours_are_periodic_and_inverse() {
        let g = CellGrid::new([4.0, 3.0], 1.0, 1.0).unwrap();
        assert_eq!(g.neighbour([0, 0], Face::WEST), [3, 0]);
        assert_eq!(g.neighbour([0, 2], Face::NORTH), [0, 0]);
        let g3 = CellGrid::new([4.0, 3.0, 5.0], 1.0, 1.0).unwrap();
        assert_eq!(g3.neighbour([1, 1, 4], Face::TOP), [1, 1, 0]);
        assert_eq!(g3.neighbour([1, 1, 0], Face::BOTTOM), [1, 1, 4]);
        for c in 0..g3.n_cells() {
            let index = g3.unflat(c);
            for code in 0..6 {
                let face = Face::from_code(code);
                assert_eq!(face.code(), code);
                let other = g3.neighbour(index, face);
                assert_eq!(g3.neighbour(other, face.opposite()), index);
            }
        }
    }

    #[test]
    fn potential_sampled_at_cell_centres_and_steps_antisymmetric() {
        let g = CellGrid::new([6.0, 4.0], 1.0, 1.0).unwrap();
        let w = |[x, y]: [f64; 2]| x * 10.0 + y;
        let p = CellPotential::from_fn(g, w).unwrap();
        assert_eq!(p.value([2, 1]), 25.0 + 1.5);
        // Crossing east from the last column wraps to column 0.
        assert_eq!(p.step([5, 3], Face::EAST), w([0.5, 3.5]) - w([5.5, 3.5]));
        for i in 0..6 {
            for j in 0..4 {
                let other = p.grid().neighbour([i, j], Face::NORTH);
                assert_eq!(p.step([i, j], Face::NORTH), -p.step(other, Face::SOUTH));
            }
        }
        let g3 = CellGrid::new([3.0, 4.0, 5.0], 1.0, 1.0).unwrap();
        let p3 = CellPotential::from_fn(g3, |[x, y, z]| 100.0 * x + 10.0 * y + z).unwrap();
        assert_eq!(p3.value([1, 2, 3]), 150.0 + 25.0 + 3.5);
        assert_eq!(p3.step([1, 2, 4], Face::TOP), 0.5 - 4.5);
    }

    #[test]
    fn rejects_non_finite_or_misshaped_values() {
        let g = CellGrid::new([2.0, 2.0], 1.0, 1.0).unwrap();
        assert!(matches!(
            CellPotential::from_values(g.clone(), vec![0.0, 1.0, f64::INFINITY, 0.0]),
            Err(GridError::NonFinite { index: 2, .. })
        ));
        assert!(matches!(
            CellPotential::from_values(g, vec![0.0; 3]),
            Err(GridError::WrongLength {
                expected: 4,
                got: 3
            })
        ));
    }

    #[test]
    fn crossing_conserves_mechanical_energy() {
        let m = 1.7;
        for &(vn, du) in &[
            (2.0, 1.0),
            (-2.0, 1.0),
            (0.3, -4.0),
            (-1e-3, -1e-6),
            (5.0, 3.0),
        ] {
            match barrier_crossing(vn, du, m) {
                Crossing::Crossed { normal_velocity } => {
                    let e_before = 0.5 * m * vn * vn;
                    let e_after = 0.5 * m * normal_velocity * normal_velocity + du;
                    assert!((e_before - e_after).abs() <= 1e-14 * e_before.max(du.abs()));
                    assert_eq!(normal_velocity.signum(), vn.signum());
                }
                Crossing::Reflected { .. } => panic!("should cross: vn={vn} du={du}"),
            }
        }
    }

    #[test]
    fn insufficient_energy_reflects() {
        assert_eq!(
            barrier_crossing(1.0, 0.6, 1.0),
            Crossing::Reflected {
                normal_velocity: -1.0
            }
        );
        // Exactly the kinetic energy: reflect (never leave a disk at rest on a face).
        assert_eq!(
            barrier_crossing(2.0, 2.0, 1.0),
            Crossing::Reflected {
                normal_velocity: -2.0
            }
        );
    }
}
