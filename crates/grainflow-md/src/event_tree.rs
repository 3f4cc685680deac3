//! The event calendar: one scheduled event per disk in a complete binary tournament
//! tree (O(log N) update, the root is the next event, no stale entries).

/// One node of the event tree: an event time (as the bits of a non-negative f64, whose
/// integer order is the float order) and the disk it belongs to.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Entry {
    bits: u64,
    id: u32,
}

impl Entry {
    #[inline(always)]
    pub(crate) fn new(time: f64, id: usize) -> Self {
        debug_assert!(time >= 0.0, "event times are never negative");
        // + 0.0 maps -0.0 to +0.0, the only non-negative value whose bits misorder
        Entry {
            bits: (time + 0.0).to_bits(),
            id: id as u32,
        }
    }
    #[inline(always)]
    pub(crate) fn time(self) -> f64 {
        f64::from_bits(self.bits)
    }
    /// The earlier of two entries, ties to the lower index (deterministic). Which one
    /// wins is unpredictable, so a branch would mispredict half the time: select instead.
    #[inline(always)]
    pub(crate) fn earlier(self, other: Entry) -> Entry {
        let take = (other.bits < self.bits) | ((other.bits == self.bits) & (other.id < self.id));
        Entry {
            bits: std::hint::select_unpredictable(take, other.bits, self.bits),
            id: std::hint::select_unpredictable(take, other.id, self.id),
        }
    }
}

/// Complete binary tournament tree: leaf `size + i` holds disk i's next event; each
/// inner node holds a copy of the earlier of its children. Carrying the time in the
/// node (not only the index) makes an update a chain of compares whose sibling loads
/// are independent of each other, instead of dependent index-then-time loads.
#[derive(Debug, Clone)]
pub(crate) struct EventTree {
    size: usize,
    node: Vec<Entry>,
}

impl EventTree {
    pub(crate) fn new(n: usize) -> Self {
        let size = n.max(1).next_power_of_two();
        let idle = |id: usize| Entry::new(f64::INFINITY, id);
        let mut node = vec![idle(0); 2 * size];
        for i in 0..size {
            node[size + i] = idle(i);
        }
        for k in (1..size).rev() {
            node[k] = node[2 * k].earlier(node[2 * k + 1]);
        }
        EventTree { size, node }
    }
    #[inline]
    pub(crate) fn set(&mut self, i: usize, time: f64) {
        let mut k = self.size + i;
        let mut cur = Entry::new(time, i);
        let node = &mut self.node[..];
        node[k] = cur;
        while k > 1 {
            cur = cur.earlier(node[k ^ 1]);
            k >>= 1;
            node[k] = cur;
        }
    }
    #[inline(always)]
    pub(crate) fn time(&self, i: usize) -> f64 {
        self.node[self.size + i].time()
    }
    /// The earliest event: (disk, time).
    #[inline(always)]
    pub(crate) fn top(&self) -> (usize, f64) {
        let e = self.node[1];
        (e.id as usize, e.time())
    }
    /// Shift every time by -dt: the order, hence the tree, is unchanged (every
    /// inner node is a copy of a leaf, so it shifts to the same value).
    pub(crate) fn shift(&mut self, dt: f64) {
        for e in self.node.iter_mut() {
            *e = Entry::new(e.time() - dt, e.id as usize);
        }
    }
    pub(crate) fn leaf_times(&self, n: usize) -> Vec<f64> {
        (0..n).map(|i| self.time(i)).collect()
    }
}
