//! The run loop: events in time order until the end time, the collapse test, the
//! prefetches of large boxes, time rebasing and the closing of measurement blocks.

use super::*;

impl<const D: usize, R: CollisionRule> Simulation<D, R> {
    /// Start accumulating measurements from now.
    /// Sum the collisional transfer along axis 0 (`Transfer`) at every collision while
    /// measuring, from now on (`on`), or stop summing it.
    pub fn measure_transfer(&mut self, on: bool) {
        self.transfer_on = on;
    }

    /// Sum the gas layer around the obstacle (`WallLayer`: control spheres of `radii`,
    /// `n_theta` polar bins) while measuring, from zero sums now; an error without an
    /// obstacle or with bad spheres.
    pub fn measure_wall_layer(&mut self, radii: &[f64], n_theta: usize) -> Result<(), SetupError> {
        let Some(held) = &self.obstacle else {
            return Err(SetupError::bad(
                "wall_layer",
                "the wall layer is measured around an obstacle, and there is none".to_string(),
            ));
        };
        let ob = held.obstacle;
        // a flight (within one cell) near the half-box planes would be in two images
        let g = self.geo;
        let room = g.lengths.iter().copied().fold(f64::INFINITY, f64::min) / 2.0
            - 0.5 * g.h * (D as f64).sqrt();
        if let Some(&last) = radii.last() {
            if last > room {
                return Err(SetupError::bad(
                    "wall_layer",
                    format!(
                        "the control spheres must stay within {room} of the obstacle's centre (half the box less half a cell's diagonal), got {last}"
                    ),
                ));
            }
        }
        self.flush_wall_layer();
        self.wall_layer = Some(WallLayer::new(ob.centre, ob.radius, radii, n_theta)?);
        Ok(())
    }

    /// Stop summing the wall layer (its sums are dropped).
    pub fn stop_wall_layer(&mut self) {
        self.flush_wall_layer();
        self.wall_layer = None;
    }

    /// Bring every particle's measurements up to now, so that a wall layer switched on or
    /// off now sees exactly the flights from now on (the per-cell integrals are unchanged:
    /// the same segments, split).
    fn flush_wall_layer(&mut self) {
        if self.measuring {
            let now = self.now;
            for i in 0..self.n {
                self.accumulate(i, now);
            }
        }
    }

    pub fn start_measuring(&mut self) {
        let now = self.now;
        self.particles.iter_mut().for_each(|p| p.acc_t = now);
        self.measuring = true;
        self.block_start = now;
    }

    /// Run for `duration` time units (absolute end time epoch + now + duration).
    /// Returns the number of events processed. `stop` is polled every 2^16 events (a
    /// caller's interrupt); the run also stops, with `collapsed()` true, when those 2^16
    /// events took less time than COLLAPSE_RATE allows (an inelastic collapse).
    /// The loop runs with the instruction set `isa::selected()` found (same results).
    pub fn run(&mut self, duration: f64, stop: impl FnMut(u64) -> bool) -> u64 {
        self.run_with(crate::isa::selected(), duration, stop)
    }

    /// `run` with the loop of a given instruction set: X86V3 only where the CPU has it
    /// (`isa::selected()` says), otherwise the baseline loop.
    pub(crate) fn run_with(
        &mut self,
        isa: crate::isa::Isa,
        duration: f64,
        stop: impl FnMut(u64) -> bool,
    ) -> u64 {
        #[cfg(target_arch = "x86_64")]
        if isa == crate::isa::Isa::X86V3 && crate::isa::available(isa) {
            // SAFETY: the CPU has every feature `run_v3` is compiled for
            return unsafe { self.run_v3(duration, stop) };
        }
        let _ = isa;
        self.run_events(duration, stop)
    }

    /// The event loop compiled for x86-64-v3 without FMA (`isa`): the same operations
    /// in the same order, so the same trajectories bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,movbe,popcnt,sse3,ssse3,sse4.1,sse4.2")]
    unsafe fn run_v3(&mut self, duration: f64, stop: impl FnMut(u64) -> bool) -> u64 {
        self.run_events(duration, stop)
    }

    /// The event loop (`run`), inlined into each instruction-set variant.
    #[inline(always)]
    pub(super) fn run_events(&mut self, duration: f64, mut stop: impl FnMut(u64) -> bool) -> u64 {
        let mut end = self.now + duration;
        let mut events = 0u64;
        // the prefetches pay where the per-cell arrays or the tree outgrow the caches
        let prefetching = self.prefetching();
        self.collapsed = false;
        let mut check_time = self.time();
        loop {
            let next_block = if self.measuring {
                self.block_start + self.params.block
            } else {
                f64::INFINITY
            };
            let (i, top_time) = self.events.top();
            if !top_time.is_finite() {
                break;
            }
            let horizon = end.min(next_block);
            if top_time > horizon {
                if next_block <= end {
                    self.now = next_block;
                    self.flush_block();
                    continue;
                }
                break;
            }
            self.now = top_time.max(self.now);
            self.events.prefetch_path(i);
            self.ahead = NONE;
            if prefetching {
                if let Some(r) = self.events.runner_up(i) {
                    // the next event's records, loading while this event is processed
                    crate::event_tree::prefetch_record(self.book.as_ptr().wrapping_add(r));
                    crate::event_tree::prefetch_record(self.particles.as_ptr().wrapping_add(r));
                    self.ahead = r as u32;
                }
            }
            let j = self.book[i].partner;
            if j >= FACE_BASE {
                if j == OBSTACLE {
                    self.obstacle_hit(i);
                } else {
                    self.crossing(i, Face::from_code(j - FACE_BASE));
                }
            } else {
                let j = j as usize;
                if self.book[i].partner_traj != self.book[j].traj {
                    self.counts.stale += 1;
                    self.schedule(i);
                    continue;
                }
                self.collision(i, j);
            }
            events += 1;
            if self.now > REBASE_INTERVAL {
                let shift = self.now;
                self.rebase();
                end -= shift;
            }
            if events & 0xFFFF == 0 {
                let t = self.time();
                let rate = 65536.0 / ((t - check_time) * self.n as f64);
                check_time = t;
                // NaN (no time passed at all) counts as a collapse too
                self.collapsed = rate.is_nan() || rate > COLLAPSE_RATE;
                if self.collapsed || stop(events) {
                    // stopped early: the end time is where we are
                    end = self.now;
                    break;
                }
            }
        }
        // The dynamical state is left untouched (particles keep their local clocks), so
        // that splitting a run does not change it; `measured()` adds the pending segments.
        self.now = end.max(self.now);
        events
    }

    /// Whether the cache hints pay: the per-cell arrays or the event tree and the particle
    /// records outgrow the caches (one condition for the run loop and the crossings).
    #[inline(always)]
    pub(super) fn prefetching(&self) -> bool {
        self.head.len() >= PREFETCH_MIN_CELLS || self.n > PREFETCH_MIN_PARTICLES
    }

    /// Prefetch for the expected next event (`ahead`), whose records were asked for at
    /// this event's start and have arrived by its middle: what its crossing will touch,
    /// or its collision partner's records.
    #[inline(always)]
    pub(super) fn prefetch_ahead(&self) {
        let r = self.ahead as usize;
        if self.ahead == NONE || r >= self.n {
            return;
        }
        let code = self.book[r].partner;
        if code >= FACE_BASE {
            if code != OBSTACLE {
                let face = Face::from_code(code - FACE_BASE);
                let here = self.particles[r].cell as usize;
                let (nc, next) = self.across(r, face, here);
                self.prefetch_crossing(r, here, next, face.axis(), nc);
            }
        } else {
            crate::event_tree::prefetch_record(self.particles.as_ptr().wrapping_add(code as usize));
            crate::event_tree::prefetch_record(self.book.as_ptr().wrapping_add(code as usize));
        }
    }

    pub(crate) fn rebase(&mut self) {
        let now = self.now;
        for i in 0..self.n {
            self.advance(i, now);
            self.particles[i].t = 0.0;
            self.particles[i].acc_t = 0.0;
        }
        // a common shift keeps the order of the scheduled events: no rebuild needed
        self.events.shift(now);
        self.block_start -= now;
        self.epoch += now;
        self.now = 0.0;
    }

    pub(crate) fn flush_block(&mut self) {
        let now = self.now;
        for i in 0..self.n {
            self.accumulate(i, now); // measurements only: the dynamics is not touched
        }
        let span = now - self.block_start;
        if span > 0.0 {
            self.acc.close_block(&self.block_acc, span);
            self.block_acc.iter_mut().for_each(|v| *v = 0.0);
        }
        self.block_start = now;
    }
}

/// Grids of at least this many cells get the prefetches of `Simulation::prefetch_crossing`:
/// their per-cell arrays (~100 bytes a cell) outgrow the 2 MB second-level cache. In a
/// smaller grid the lines are there already and the hints only cost instructions
/// (measured: 0.98 at 3600 cells, 1.12 at 230400, 1.30 at 3.6e6).
pub(crate) const PREFETCH_MIN_CELLS: usize = 1 << 15;

/// ... or more particles than this: their records (~100 bytes each) and the event tree's
/// lower levels outgrow the first-level caches.
pub(crate) const PREFETCH_MIN_PARTICLES: usize = 4096;
