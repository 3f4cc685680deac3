//! Square-cell grid on a periodic rectangular box and the piecewise-constant
//! potential living on it.
//!
//! Conventions (shared/design/conventions.md): origin at the box corner,
//! cell (i, j) covers [i h, (i+1) h) x [j h, (j+1) h), its centre is
//! ((i + 1/2) h, (j + 1/2) h); per-cell arrays are stored with axis 0 = x,
//! i.e. the flat index of cell (i, j) is `i * ny + j` (C order of an
//! (nx, ny) array), so they map onto numpy arrays without copies or transposes.

use std::fmt;

/// Why a grid or a potential could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum GridError {
    /// A length or the cell size is not a finite positive number.
    NonPositive { name: &'static str, value: f64 },
    /// The cell side is smaller than the disk diameter: a disk could then
    /// interact with disks beyond the neighbouring cells.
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
                "cell_size = {cell_size} is smaller than the disk diameter {diameter}; \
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

/// One of the four faces of a cell, named by the outward normal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Face {
    /// Normal -x.
    West,
    /// Normal +x.
    East,
    /// Normal -y.
    South,
    /// Normal +y.
    North,
}

/// A periodic rectangular box tiled by `nx * ny` square cells of side `h`.
#[derive(Debug, Clone, PartialEq)]
pub struct CellGrid {
    lx: f64,
    ly: f64,
    h: f64,
    nx: usize,
    ny: usize,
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

impl CellGrid {
    /// Build the grid of a box `lx x ly` with cells of side `cell_size`,
    /// for disks of the given `diameter` (cells must be at least that wide).
    pub fn new(lx: f64, ly: f64, cell_size: f64, diameter: f64) -> Result<Self, GridError> {
        check_positive("lx", lx)?;
        check_positive("ly", ly)?;
        check_positive("cell_size", cell_size)?;
        check_positive("diameter", diameter)?;
        if cell_size < diameter * (1.0 - DIVISIBILITY_TOL) {
            return Err(GridError::CellSmallerThanDiameter {
                cell_size,
                diameter,
            });
        }
        let nx = cells_along("lx", lx, cell_size)?;
        let ny = cells_along("ly", ly, cell_size)?;
        Ok(CellGrid {
            lx,
            ly,
            h: cell_size,
            nx,
            ny,
        })
    }

    pub fn lengths(&self) -> (f64, f64) {
        (self.lx, self.ly)
    }
    pub fn cell_size(&self) -> f64 {
        self.h
    }
    pub fn shape(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }
    pub fn n_cells(&self) -> usize {
        self.nx * self.ny
    }

    /// Flat index (axis 0 = x, C order) of cell (i, j).
    #[inline]
    pub fn flat(&self, i: usize, j: usize) -> usize {
        debug_assert!(i < self.nx && j < self.ny);
        i * self.ny + j
    }

    /// Centre of cell (i, j).
    #[inline]
    pub fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        ((i as f64 + 0.5) * self.h, (j as f64 + 0.5) * self.h)
    }

    /// Cell containing the point (x, y), after wrapping it into the box.
    #[inline]
    pub fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let xw = x.rem_euclid(self.lx);
        let yw = y.rem_euclid(self.ly);
        // `min` guards the round-off case x = lx - tiny that rounds to nx.
        let i = ((xw / self.h) as usize).min(self.nx - 1);
        let j = ((yw / self.h) as usize).min(self.ny - 1);
        (i, j)
    }

    /// The periodic neighbour of cell (i, j) across `face`.
    #[inline]
    pub fn neighbour(&self, i: usize, j: usize, face: Face) -> (usize, usize) {
        match face {
            Face::West => ((i + self.nx - 1) % self.nx, j),
            Face::East => ((i + 1) % self.nx, j),
            Face::South => (i, (j + self.ny - 1) % self.ny),
            Face::North => (i, (j + 1) % self.ny),
        }
    }
}

/// Piecewise-constant potential energy on a `CellGrid`.
#[derive(Debug, Clone, PartialEq)]
pub struct CellPotential {
    grid: CellGrid,
    values: Vec<f64>,
}

impl CellPotential {
    /// Potential whose value in each cell is `w(x0, y0)` at the cell centre,
    /// exactly as in the paper's simulations.
    pub fn from_fn<F: Fn(f64, f64) -> f64>(grid: CellGrid, w: F) -> Result<Self, GridError> {
        let (nx, ny) = grid.shape();
        let mut values = Vec::with_capacity(nx * ny);
        for i in 0..nx {
            for j in 0..ny {
                let (x, y) = grid.centre(i, j);
                values.push(w(x, y));
            }
        }
        Self::from_values(grid, values)
    }

    /// Potential from given cell values (flat, axis 0 = x).
    pub fn from_values(grid: CellGrid, values: Vec<f64>) -> Result<Self, GridError> {
        if values.len() != grid.n_cells() {
            return Err(GridError::WrongLength {
                expected: grid.n_cells(),
                got: values.len(),
            });
        }
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(GridError::NonFinite { index, value });
        }
        Ok(CellPotential { grid, values })
    }

    pub fn grid(&self) -> &CellGrid {
        &self.grid
    }
    pub fn values(&self) -> &[f64] {
        &self.values
    }
    #[inline]
    pub fn value(&self, i: usize, j: usize) -> f64 {
        self.values[self.grid.flat(i, j)]
    }

    /// Potential step dU = W(neighbour) - W(cell) met by a disk leaving cell
    /// (i, j) through `face`.
    #[inline]
    pub fn step(&self, i: usize, j: usize, face: Face) -> f64 {
        let (k, l) = self.grid.neighbour(i, j, face);
        self.value(k, l) - self.value(i, j)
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
        let g = CellGrid::new(12.0, 6.0, 1.5, 1.0).unwrap();
        assert_eq!(g.shape(), (8, 4));
        assert_eq!(g.centre(0, 0), (0.75, 0.75));
        assert_eq!(g.centre(7, 3), (11.25, 5.25));
        assert_eq!(g.flat(2, 3), 2 * 4 + 3);
    }

    #[test]
    fn rejects_bad_grids() {
        assert!(matches!(
            CellGrid::new(10.0, 6.0, 1.5, 1.0),
            Err(GridError::NotDivisible { name: "lx", .. })
        ));
        assert!(matches!(
            CellGrid::new(10.0, 6.0, 0.5, 1.0),
            Err(GridError::CellSmallerThanDiameter { .. })
        ));
        assert!(matches!(
            CellGrid::new(-1.0, 6.0, 1.0, 1.0),
            Err(GridError::NonPositive { name: "lx", .. })
        ));
        assert!(matches!(
            CellGrid::new(f64::NAN, 6.0, 1.0, 1.0),
            Err(GridError::NonPositive { .. })
        ));
    }

    #[test]
    fn cell_of_wraps_periodically_and_is_consistent_with_centres() {
        let g = CellGrid::new(5.0, 3.0, 1.0, 1.0).unwrap();
        for i in 0..5 {
            for j in 0..3 {
                let (x, y) = g.centre(i, j);
                assert_eq!(g.cell_of(x, y), (i, j));
                assert_eq!(g.cell_of(x + 5.0, y - 3.0), (i, j));
            }
        }
        // Round-off just below the box edge must not give an index out of range.
        let below = |v: f64| f64::from_bits(v.to_bits() - 1);
        assert_eq!(g.cell_of(below(5.0), below(3.0)), (4, 2));
        assert_eq!(g.cell_of(-1e-300, 0.0).0, 4);
    }

    #[test]
    fn neighbours_are_periodic_and_inverse() {
        let g = CellGrid::new(4.0, 3.0, 1.0, 1.0).unwrap();
        assert_eq!(g.neighbour(0, 0, Face::West), (3, 0));
        assert_eq!(g.neighbour(0, 2, Face::North), (0, 0));
        for i in 0..4 {
            for j in 0..3 {
                let (a, b) = g.neighbour(i, j, Face::East);
                assert_eq!(g.neighbour(a, b, Face::West), (i, j));
                let (a, b) = g.neighbour(i, j, Face::North);
                assert_eq!(g.neighbour(a, b, Face::South), (i, j));
            }
        }
    }

    #[test]
    fn potential_sampled_at_cell_centres_and_steps_antisymmetric() {
        let g = CellGrid::new(6.0, 4.0, 1.0, 1.0).unwrap();
        let w = |x: f64, y: f64| x * 10.0 + y;
        let p = CellPotential::from_fn(g, w).unwrap();
        assert_eq!(p.value(2, 1), 25.0 + 1.5);
        let (i, j) = (5, 3);
        // Crossing east from the last column wraps to column 0.
        assert_eq!(p.step(i, j, Face::East), w(0.5, 3.5) - w(5.5, 3.5));
        for i in 0..6 {
            for j in 0..4 {
                let (k, l) = p.grid().neighbour(i, j, Face::North);
                assert_eq!(p.step(i, j, Face::North), -p.step(k, l, Face::South));
            }
        }
    }

    #[test]
    fn rejects_non_finite_or_misshaped_values() {
        let g = CellGrid::new(2.0, 2.0, 1.0, 1.0).unwrap();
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
