//! The cell lists: the 3^D neighbourhood of a particle (offset tables, no wrap tests),
//! insertion and removal in the intrusive per-cell lists, local coordinates in a cell,
//! and the overlap check.

use super::*;

impl<const D: usize, R: CollisionRule> Simulation<D, R> {
    /// Any overlapping pair (debug check), by cell neighbourhoods.
    pub fn find_overlap(&self) -> Option<(usize, usize)> {
        let s2 = self.params.diameter * self.params.diameter;
        for i in 0..self.n {
            let ri = self.particles[i].at(self.now);
            for j in self.neighbours(i) {
                if j <= i {
                    continue;
                }
                let d = self.geo.separation(&ri, &self.particles[j].at(self.now));
                if dot(&d, &d) < s2 * (1.0 - 1e-9) {
                    return Some((i, j));
                }
            }
        }
        None
    }

    /// Calls `visit` with each of the 3^D cells around particle i's cell (periodic),
    /// axis 0 outermost, each offset in the order c - 1, c, c + 1. The loops are written
    /// out per dimension (D is a constant: the other branch is compiled away), so that
    /// no block of cell indices is materialised.
    #[inline(always)]
    pub(crate) fn for_each_neighbour_cell(&self, i: usize, mut visit: impl FnMut(usize)) {
        let index = self.book[i].cidx;
        let table = &self.neighbour_offsets;
        let first = &table[0][index[0] as usize];
        let last = &table[D - 1][index[D - 1] as usize];
        for &a in first {
            if D == 2 {
                for &b in last {
                    visit((a + b) as usize);
                }
            } else {
                for &b in &table[1][index[1] as usize] {
                    for &c in last {
                        visit((a + b + c) as usize);
                    }
                }
            }
        }
    }

    /// The list heads of the 3^D cells around particle i's cell, in the order of
    /// `for_each_neighbour_cell`, into `heads`, and the bit mask of the non-empty ones.
    /// Away from the box faces along the last (contiguous) axis, the three cells
    /// y - 1, y, y + 1 of each column of the block are adjacent in memory: one 16-byte
    /// load and one compare give their heads and occupancy (x86_64; elsewhere, and at
    /// the faces, one cell at a time). Every slot below 3^D is written (the array need
    /// not be initialised: 28 stores a call saved).
    #[inline(always)]
    pub(crate) fn gather_heads(&self, i: usize, heads: &mut [MaybeUninit<u32>; 28]) -> u32 {
        let index = self.book[i].cidx;
        let y = index[D - 1] as usize;
        let head = &self.head[..];
        #[cfg(target_arch = "x86_64")]
        if y >= 1 && y + 3 <= self.geo.shape[D - 1] {
            use std::arch::x86_64::*;
            let table = &self.neighbour_offsets;
            let first = &table[0][index[0] as usize];
            let mut occupied = 0u32;
            let mut slot = 0;
            // SAFETY: each column base is a flat cell index with last coordinate 0, so
            // base + y - 1 .. base + y + 2 are the cells (column, y - 1 ..= y + 2) with
            // y + 2 < shape[D - 1]: inside the column, below head.len(). The store writes
            // heads[slot .. slot + 4] with slot <= 3 (2D: 6, 3D: 24) + 3 < 28. SSE2 is
            // part of x86_64.
            unsafe {
                let none = _mm_set1_epi32(-1);
                let mut column = |base: usize, heads: &mut [MaybeUninit<u32>; 28]| {
                    debug_assert!(base + y + 2 < head.len() && slot + 4 <= heads.len());
                    let v = _mm_loadu_si128(head.as_ptr().add(base + y - 1).cast());
                    _mm_storeu_si128(heads.as_mut_ptr().add(slot).cast(), v);
                    let empty = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(v, none)));
                    occupied |= ((!empty as u32) & 7) << slot;
                    slot += 3;
                };
                for &a in first {
                    if D == 2 {
                        column(a as usize, heads);
                    } else {
                        for &b in &table[1][index[1] as usize] {
                            column((a + b) as usize, heads);
                        }
                    }
                }
            }
            return occupied;
        }
        let mut occupied = 0u32;
        let mut len = 0;
        self.for_each_neighbour_cell(i, |c| {
            debug_assert!(c < head.len());
            // SAFETY: c is a sum of `neighbour_offsets` entries, one per axis, each below
            // shape[k] * strides[k]: a flat cell index, below n_cells = head.len()
            let first = unsafe { *head.get_unchecked(c) };
            heads[len].write(first);
            occupied |= ((first != NONE) as u32) << len;
            len += 1;
        });
        occupied
    }

    pub(crate) fn neighbours(&self, i: usize) -> Vec<usize> {
        let mut out = Vec::new();
        self.for_each_neighbour_cell(i, |c| {
            let mut j = self.head[c];
            while j != NONE {
                if j as usize != i {
                    out.push(j as usize);
                }
                j = self.particles[j as usize].next;
            }
        });
        out
    }

    #[inline]
    pub(crate) fn insert(&mut self, i: usize, c: usize) {
        let index = self.grid().unflat(c).map(|v| v as u32);
        self.insert_at(i, c, index);
    }

    #[inline(always)]
    pub(crate) fn insert_at(&mut self, i: usize, c: usize, index: [u32; D]) {
        let h = self.head[c];
        self.particles[i].next = h;
        self.book[i].prev = NONE;
        if h != NONE {
            self.book[h as usize].prev = i as u32;
        }
        self.head[c] = i as u32;
        self.particles[i].cell = c as u32;
        self.particles[i].w = self.potential.values()[c];
        self.book[i].cidx = index;
    }

    #[inline(always)]
    pub(crate) fn remove(&mut self, i: usize) {
        let (p, n) = (self.book[i].prev, self.particles[i].next);
        if p != NONE {
            self.particles[p as usize].next = n;
        } else {
            self.head[self.particles[i].cell as usize] = n;
        }
        if n != NONE {
            self.book[n as usize].prev = p;
        }
    }

    /// Local coordinates of particle i (at `ri`, time `now`) inside its own cell.
    #[inline(always)]
    pub(crate) fn local(&self, i: usize, ri: &[f64; D]) -> [f64; D] {
        let g = &self.geo;
        // The cell index is authoritative; a position may sit one box length below it (a
        // crossing of the face at 0 leaves r = 0 in the last cell), never above it: so the
        // one-sided wrap, the same values as `Geometry::wrap` in fewer instructions.
        std::array::from_fn(|k| {
            let d = ri[k] - self.book[i].cidx[k] as f64 * g.h;
            debug_assert!(d <= 0.5 * g.lengths[k], "a position above its cell");
            std::hint::select_unpredictable(d < -0.5 * g.lengths[k], d + g.lengths[k], d)
        })
    }
}

/// The table of `Simulation::neighbour_offsets`: for axis k and coordinate c, the flat
/// offsets (c - 1) s_k, c s_k, (c + 1) s_k, periodic (s_k the stride of axis k).
pub(super) fn neighbour_offsets<const D: usize>(grid: &CellGrid<D>) -> [Vec<[u32; 3]>; D] {
    let (shape, strides) = (grid.shape(), grid.strides());
    std::array::from_fn(|k| {
        let (n, s) = (shape[k], strides[k]);
        (0..n)
            .map(|c| [(c + n - 1) % n, c, (c + 1) % n].map(|v| (v * s) as u32))
            .collect()
    })
}
