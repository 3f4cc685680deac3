//! The event calendar: one scheduled event per particle in a complete binary tournament
//! tree (O(log N) update, the root is the next event, no stale entries).

// --- the scheduled-event codes: what a particle's partner field holds ---

/// Scheduled-event codes FACE_BASE + `Face::code()` (0..2D) mean a face crossing;
/// smaller values are collision partners.
pub(crate) const FACE_BASE: u32 = u32::MAX - 7;

/// End of a cell list.
pub(crate) const NONE: u32 = u32::MAX;

/// Scheduled-event code of a collision with the obstacle (above every face code).
pub(crate) const OBSTACLE: u32 = FACE_BASE + 6;

/// One node of the event tree: an event time (as the bits of a non-negative f64, whose
/// integer order is the float order) and the particle it belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key {
    bits: u64,
    id: u32,
}

#[inline(always)]
fn key(time: f64, id: usize) -> Key {
    debug_assert!(time >= 0.0, "event times are never negative");
    // + 0.0 maps -0.0 to +0.0, the only non-negative value whose bits misorder
    Key {
        bits: (time + 0.0).to_bits(),
        id: id as u32,
    }
}

/// The earlier of two keys, ties to the lower index (deterministic). Which one wins is
/// unpredictable, so a branch would mispredict half the time: select each field
/// (a select on a packed u128 is compiled to a branch).
#[inline(always)]
fn earlier(a: Key, b: Key) -> Key {
    let take = (b.bits < a.bits) | ((b.bits == a.bits) & (b.id < a.id));
    pick(take, a, b)
}

/// `b` if `take`, else `a`, without a branch.
#[inline(always)]
fn pick(take: bool, a: Key, b: Key) -> Key {
    Key {
        bits: std::hint::select_unpredictable(take, b.bits, a.bits),
        id: std::hint::select_unpredictable(take, b.id, a.id),
    }
}

/// A cache hint for the line holding `p` (nothing where the target has no such hint).
#[inline(always)]
pub(crate) fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults, whatever the address
    unsafe {
        std::arch::x86_64::_mm_prefetch(p.cast::<i8>(), std::arch::x86_64::_MM_HINT_T0);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Cache hints for every line of the record `p` points to (records are line-aligned).
#[inline(always)]
pub(crate) fn prefetch_record<T>(p: *const T) {
    let mut offset = 0;
    while offset < std::mem::size_of::<T>() {
        prefetch(p.cast::<u8>().wrapping_add(offset));
        offset += 64;
    }
}

/// Complete binary tournament tree: leaf `size + i` holds particle i's next event;
/// each inner node holds a copy of the earlier of its children. Carrying the time in
/// the node (not only the index) makes an update a chain of compares whose sibling
/// loads are independent of each other, instead of dependent index-then-time loads.
/// Times and winners are two arrays (not one array of 16-byte keys) so that a node's
/// address is an index scaled by the load itself: no shifts in the update loop.
/// The inner nodes are a function of the leaves (ties go to the lower index), so a
/// tree rebuilt from a checkpoint's leaves is the tree that was saved.
#[derive(Debug, Clone)]
pub(crate) struct EventTree {
    size: usize,
    levels: u32,
    /// per node, the bits of the winning time
    bits: Vec<u64>,
    /// per node, the winning particle
    ids: Vec<u32>,
}

impl EventTree {
    pub(crate) fn new(n: usize) -> Self {
        let size = n.max(1).next_power_of_two();
        let never = key(f64::INFINITY, 0);
        let mut bits = crate::memory::filled(2 * size, never.bits);
        let mut ids = crate::memory::filled(2 * size, 0u32);
        for i in 0..size {
            ids[size + i] = i as u32;
        }
        for k in (1..size).rev() {
            let a = Key {
                bits: bits[2 * k],
                id: ids[2 * k],
            };
            let b = Key {
                bits: bits[2 * k + 1],
                id: ids[2 * k + 1],
            };
            let e = earlier(a, b);
            (bits[k], ids[k]) = (e.bits, e.id);
        }
        EventTree {
            size,
            levels: size.trailing_zeros(),
            bits,
            ids,
        }
    }

    /// Set particle i's event time and replay its path to the root.
    #[inline]
    pub(crate) fn set(&mut self, i: usize, time: f64) {
        assert!(i < self.size, "particle {i} outside the event tree");
        let mut k = self.size + i;
        let mut cur = key(time, i);
        let (bits, ids) = (self.bits.as_mut_ptr(), self.ids.as_mut_ptr());
        // SAFETY: both arrays have 2 size entries and k starts below 2 size; each of the
        // `levels` steps reads the sibling k ^ 1 (< 2 size) and then halves k (>= 1), so
        // every index stays in bounds. Unchecked access removes four bounds checks per
        // level from the hottest loop of the engine.
        // Ties go to the lower index, and every index of a left subtree is below every
        // index of its right sibling: so the sibling wins a tie exactly when it is the left
        // child (k odd), and `earlier`'s index comparison reduces to adding k & 1.
        unsafe {
            *bits.add(k) = cur.bits;
            *ids.add(k) = cur.id;
            for _ in 0..self.levels {
                let s = k ^ 1;
                let sibling = *bits.add(s);
                let take = sibling < cur.bits + (k & 1) as u64;
                cur.bits = std::hint::select_unpredictable(take, sibling, cur.bits);
                cur.id = std::hint::select_unpredictable(take, *ids.add(s), cur.id);
                k >>= 1;
                *bits.add(k) = cur.bits;
                *ids.add(k) = cur.id;
            }
        }
    }

    /// Ask the cache for the siblings on particle i's path below the top of the tree (a
    /// large tree's lower levels are cold): an event reads them only at its end, when
    /// the new time is set, and by then the loads have been under way for the whole event
    /// instead of one after another. A hint only: no effect on the results.
    #[inline(always)]
    pub(crate) fn prefetch_path(&self, i: usize) {
        // the top 2^12 nodes (64 KiB) stay cached by themselves
        const COLD: u32 = 12;
        if self.levels <= COLD {
            return;
        }
        let mut k = self.size + i;
        for _ in 0..self.levels - COLD {
            prefetch(self.bits.as_ptr().wrapping_add(k ^ 1));
            prefetch(self.ids.as_ptr().wrapping_add(k ^ 1));
            k >>= 1;
        }
    }

    /// The particle that most likely has the next event after i's: the earliest of the
    /// subtrees beside i's path through the top 11 levels of the tree (cached, like the
    /// root; the whole path in a smaller tree). Exact unless i's (or its partner's) new
    /// event comes sooner, or the runner-up sits in the same bottom subtree as i (below
    /// the top 11 levels: a fraction 2^(levels - 11) / N of the events); meant as a
    /// prefetch target, so a miss costs nothing but the hint. None for a single leaf.
    #[inline(always)]
    pub(crate) fn runner_up(&self, i: usize) -> Option<usize> {
        const TOP: u32 = 11;
        let top = self.levels.min(TOP);
        if top == 0 {
            return None;
        }
        let mut k = (self.size + i) >> (self.levels - top);
        let (mut best, mut id) = (u64::MAX, 0u32);
        for _ in 0..top {
            let s = k ^ 1;
            let take = self.bits[s] < best;
            best = std::hint::select_unpredictable(take, self.bits[s], best);
            id = std::hint::select_unpredictable(take, self.ids[s], id);
            k >>= 1;
        }
        Some(id as usize)
    }

    /// Heap bytes held.
    pub(crate) fn bytes(&self) -> usize {
        self.bits.capacity() * std::mem::size_of::<u64>()
            + self.ids.capacity() * std::mem::size_of::<u32>()
    }

    #[inline(always)]
    pub(crate) fn time(&self, i: usize) -> f64 {
        f64::from_bits(self.bits[self.size + i])
    }

    /// The earliest event: (particle, time).
    #[inline(always)]
    pub(crate) fn top(&self) -> (usize, f64) {
        (self.ids[1] as usize, f64::from_bits(self.bits[1]))
    }

    /// Shift every time by -dt: the order, hence the tree, is unchanged (every
    /// inner node is a copy of a leaf, so it shifts to the same value).
    pub(crate) fn shift(&mut self, dt: f64) {
        for b in self.bits.iter_mut() {
            *b = key(f64::from_bits(*b) - dt, 0).bits;
        }
    }

    pub(crate) fn leaf_times(&self, n: usize) -> Vec<f64> {
        (0..n).map(|i| self.time(i)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_root_is_the_earliest_event_with_ties_to_the_lower_index() {
        let mut t = EventTree::new(5);
        for (i, time) in [3.0, 1.5, 2.0, 1.5, 9.0].into_iter().enumerate() {
            t.set(i, time);
        }
        assert_eq!(t.top(), (1, 1.5));
        t.set(1, 4.0);
        assert_eq!(t.top(), (3, 1.5));
        t.set(3, f64::INFINITY);
        assert_eq!(t.top(), (2, 2.0));
        t.set(4, -0.0); // -0.0 orders as 0
        assert_eq!(t.top().0, 4);
        t.shift(0.0);
        assert_eq!(t.leaf_times(5), vec![3.0, 4.0, 2.0, f64::INFINITY, 0.0]);
    }

    #[test]
    fn the_runner_up_is_the_next_event_unless_it_shares_the_winners_bottom_subtree() {
        let n = 20_000; // 2^15 leaves: 15 levels, bottom subtrees of 2^4 leaves
        let mut t = EventTree::new(n);
        assert_eq!(EventTree::new(1).runner_up(0), None);
        // a small tree: the whole path, so the runner-up is exactly the second earliest
        let mut small = EventTree::new(37);
        for (i, time) in (0..37).map(|i| (i, ((i * 17) % 37) as f64)) {
            small.set(i, time);
        }
        for _ in 0..100 {
            let (i, time) = small.top();
            let r = small.runner_up(i).unwrap();
            small.set(i, time + 37.0);
            assert_eq!(small.top().0, r);
        }
        let mut x = 0.25f64;
        for i in 0..n {
            x = (x * 3.7 + 0.13).fract();
            t.set(i, x * 1e3);
        }
        let (mut exact, mut same_subtree) = (0, 0);
        for _ in 0..5000 {
            let (i, _) = t.top();
            let r = t.runner_up(i).unwrap();
            x = (x * 3.7 + 0.13).fract();
            t.set(i, t.time(i) + 1e3 * (1.0 + x)); // later than every pending event
            let (next, _) = t.top();
            if next == r {
                exact += 1;
            } else {
                assert_eq!(
                    next >> 4,
                    i >> 4,
                    "the runner-up missed outside i's bottom subtree"
                );
                same_subtree += 1;
            }
        }
        assert!(
            exact > 4900,
            "runner-up right {exact} times of 5000 ({same_subtree} in the subtree)"
        );
    }

    #[test]
    fn a_tree_rebuilt_from_its_leaves_has_the_same_nodes() {
        let mut a = EventTree::new(37);
        let mut x = 0.5f64;
        for step in 0..2000 {
            x = (x * 3.7 + 0.13).fract();
            a.set(step % 37, (x * 8.0).floor()); // many exact ties
        }
        let mut b = EventTree::new(37);
        for (i, time) in a.leaf_times(37).into_iter().enumerate() {
            b.set(i, time);
        }
        assert_eq!((a.bits, a.ids), (b.bits, b.ids));
    }
}
