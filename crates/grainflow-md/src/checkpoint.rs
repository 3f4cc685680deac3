//! Checkpoints: the complete engine state as bytes, restored bit for bit.

use crate::collision::CollisionRule;
use crate::error::SetupError;
use crate::event_tree::EventTree;
use crate::grid::{CellGrid, CellPotential};
use crate::measure::{Accumulators, Counts};
use crate::rng::Rng;
use crate::sim::{check_params, Geometry, Params, Simulation, FACE_BASE, NONE};

fn corrupt(what: &str) -> SetupError {
    SetupError::CheckpointCorrupt(what.to_string())
}

/// Format tag of `Simulation::to_bytes`; bump when the layout changes.
pub const CHECKPOINT_FORMAT: u64 = 3;
const MAGIC: &[u8; 8] = b"GFMDCKPT";

struct Writer(Vec<u8>);
impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.f64(x);
        }
    }
    fn u64s(&mut self, v: impl ExactSizeIterator<Item = u64>) {
        self.u64(v.len() as u64);
        for x in v {
            self.u64(x);
        }
    }
}

struct Reader<'a>(&'a [u8], usize);
impl<'a> Reader<'a> {
    fn u64(&mut self) -> Result<u64, SetupError> {
        let end = self.1 + 8;
        let b = self
            .0
            .get(self.1..end)
            .ok_or(SetupError::CheckpointTruncated)?;
        self.1 = end;
        Ok(u64::from_le_bytes(b.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, SetupError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn f64s(&mut self) -> Result<Vec<f64>, SetupError> {
        let n = self.u64()? as usize;
        (0..n).map(|_| self.f64()).collect()
    }
    fn u64s(&mut self) -> Result<Vec<u64>, SetupError> {
        let n = self.u64()? as usize;
        (0..n).map(|_| self.u64()).collect()
    }
}

impl<R: CollisionRule> Simulation<R> {
    /// The complete state (parameters, potential, particles, local clocks, scheduled
    /// events, accumulators, counters, RNG) as bytes: `from_bytes` restores it exactly,
    /// so that a run continued from a checkpoint is bit-for-bit the uninterrupted run.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer(Vec::new());
        w.0.extend_from_slice(MAGIC);
        w.u64(CHECKPOINT_FORMAT);
        let g = self.geo;
        for v in [
            g.lx,
            g.ly,
            g.h,
            self.params.alpha,
            self.params.delta,
            self.params.mass,
            self.params.diameter,
            self.params.block,
        ] {
            w.f64(v);
        }
        w.f64s(self.potential.values());
        for v in [&self.x, &self.y, &self.vx, &self.vy, &self.t, &self.acc_t] {
            w.f64s(v);
        }
        w.u64s(self.cell.iter().map(|&c| c as u64));
        w.u64s(self.traj.iter().copied());
        for list in [&self.head, &self.next, &self.prev] {
            w.u64s(list.iter().map(|&v| v as u64));
        }
        w.u64s(self.partner.iter().map(|&p| p as u64));
        w.u64s(self.partner_traj.iter().copied());
        w.f64s(&self.events.leaf_times(self.n));
        for v in [
            self.now,
            self.epoch,
            self.block_start,
            self.acc.time,
            self.acc.v2,
            self.acc.v4,
        ] {
            w.f64(v);
        }
        let c = self.counts;
        for v in [
            c.collisions,
            c.crossings,
            c.reflections,
            c.stale,
            self.acc.blocks,
            self.measuring as u64,
        ] {
            w.u64(v);
        }
        for v in [
            &self.acc.count,
            &self.acc.px,
            &self.acc.py,
            &self.acc.kinetic,
        ] {
            w.f64s(v);
        }
        for k in 0..4 {
            w.f64s(&self.acc.block_sum[k]);
            w.f64s(&self.acc.block_sq[k]);
            w.f64s(&self.block_acc.iter().map(|b| b[k]).collect::<Vec<f64>>());
        }
        for v in self.rng.s {
            w.u64(v);
        }
        w.0
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, SetupError> {
        if bytes.len() < 8 || &bytes[..8] != MAGIC {
            return Err(SetupError::CheckpointForeign);
        }
        let mut r = Reader(bytes, 8);
        let format = r.u64()?;
        if format != CHECKPOINT_FORMAT {
            return Err(SetupError::CheckpointVersion {
                found: format,
                expected: CHECKPOINT_FORMAT,
            });
        }
        let (lx, ly, h) = (r.f64()?, r.f64()?, r.f64()?);
        let params = Params {
            alpha: r.f64()?,
            delta: r.f64()?,
            mass: r.f64()?,
            diameter: r.f64()?,
            block: r.f64()?,
        };
        let grid = CellGrid::new(lx, ly, h, params.diameter)
            .map_err(|e| SetupError::CheckpointCorrupt(format!("its box: {e}")))?;
        let potential = CellPotential::from_values(grid, r.f64s()?)
            .map_err(|e| SetupError::CheckpointCorrupt(format!("its potential: {e}")))?;
        let (x, y, vx, vy, t) = (r.f64s()?, r.f64s()?, r.f64s()?, r.f64s()?, r.f64s()?);
        let acc_t = r.f64s()?;
        let cell: Vec<usize> = r.u64s()?.into_iter().map(|c| c as usize).collect();
        let traj = r.u64s()?;
        let lists: Vec<Vec<u32>> = (0..3)
            .map(|_| r.u64s().map(|v| v.into_iter().map(|x| x as u32).collect()))
            .collect::<Result<_, _>>()?;
        let partner: Vec<u32> = r.u64s()?.into_iter().map(|p| p as u32).collect();
        let partner_traj = r.u64s()?;
        let times = r.f64s()?;
        // a damaged file must fail here with a reason, never panic in the dynamics
        let n = x.len();
        let cells = potential.grid().n_cells();
        let per_disk = [
            y.len(),
            vx.len(),
            vy.len(),
            t.len(),
            acc_t.len(),
            cell.len(),
            traj.len(),
            lists[1].len(),
            lists[2].len(),
            partner.len(),
            partner_traj.len(),
            times.len(),
        ];
        if per_disk.iter().any(|&m| m != n) || lists[0].len() != cells {
            return Err(corrupt("arrays of inconsistent lengths"));
        }
        if cell.iter().any(|&c| c >= cells) {
            return Err(corrupt("a cell index outside the grid"));
        }
        if partner.iter().any(|&p| p as usize >= n && p < FACE_BASE) {
            return Err(corrupt("a collision partner that does not exist"));
        }
        if lists
            .iter()
            .flatten()
            .any(|&k| k != NONE && k as usize >= n)
        {
            return Err(corrupt("a cell list naming a disk that does not exist"));
        }
        check_params(&params, potential.grid())
            .map_err(|e| corrupt(&format!("its parameters: {e}")))?;
        // build with placeholder positions of the right cells, then overwrite everything
        let mut sim = Simulation::with_state_unchecked(params, potential, x.len());
        sim.vx = vx;
        sim.vy = vy;
        sim.restore_clocks(x, y, t, traj, cell);
        sim.acc_t = acc_t;
        // the exact list order (it decides the scan order, hence ties): as saved
        let mut lists = lists.into_iter();
        sim.head = lists.next().unwrap();
        sim.next = lists.next().unwrap();
        sim.prev = lists.next().unwrap();
        let events: Vec<(f64, u32, u64)> = times
            .iter()
            .zip(partner.iter().zip(partner_traj.iter()))
            .map(|(&a, (&b, &c))| (a, b, c))
            .collect();
        sim.set_pending_events(&events);
        sim.now = r.f64()?;
        sim.epoch = r.f64()?;
        sim.block_start = r.f64()?;
        sim.acc.time = r.f64()?;
        sim.acc.v2 = r.f64()?;
        sim.acc.v4 = r.f64()?;
        sim.counts = Counts {
            collisions: r.u64()?,
            crossings: r.u64()?,
            reflections: r.u64()?,
            stale: r.u64()?,
        };
        sim.acc.blocks = r.u64()?;
        sim.measuring = r.u64()? != 0;
        sim.acc.count = r.f64s()?;
        sim.acc.px = r.f64s()?;
        sim.acc.py = r.f64s()?;
        sim.acc.kinetic = r.f64s()?;
        if [&sim.acc.count, &sim.acc.px, &sim.acc.py, &sim.acc.kinetic]
            .iter()
            .any(|a| a.len() != cells)
        {
            return Err(corrupt("accumulators of inconsistent lengths"));
        }
        for k in 0..4 {
            sim.acc.block_sum[k] = r.f64s()?;
            sim.acc.block_sq[k] = r.f64s()?;
            let column = r.f64s()?;
            if column.len() != cells
                || sim.acc.block_sum[k].len() != cells
                || sim.acc.block_sq[k].len() != cells
            {
                return Err(corrupt("block arrays of inconsistent lengths"));
            }
            for (b, v) in sim.block_acc.iter_mut().zip(column) {
                b[k] = v;
            }
        }
        for k in 0..4 {
            sim.rng.s[k] = r.u64()?;
        }
        if r.1 != bytes.len() {
            return Err(corrupt("bytes after the end of the state"));
        }
        Ok(sim)
    }

    /// An empty shell with the right sizes (no placement, no scheduling), for
    /// `with_state` and `from_bytes`.
    pub(crate) fn with_state_unchecked(params: Params, potential: CellPotential, n: usize) -> Self {
        let grid = potential.grid().clone();
        let (lx, ly) = grid.lengths();
        let (nx, ny) = grid.shape();
        let cells = grid.n_cells();
        Simulation {
            n,
            x: vec![0.0; n],
            y: vec![0.0; n],
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            t: vec![0.0; n],
            acc_t: vec![0.0; n],
            cell: vec![0; n],
            cij: vec![(0, 0); n],
            traj: vec![0; n],
            partner: vec![u32::MAX; n],
            partner_traj: vec![0; n],
            head: vec![NONE; cells],
            next: vec![NONE; n],
            prev: vec![NONE; n],
            events: EventTree::new(n),
            geo: Geometry {
                lx,
                ly,
                h: grid.cell_size(),
                nx,
                ny,
            },
            now: 0.0,
            epoch: 0.0,
            counts: Counts::default(),
            measuring: false,
            acc: Accumulators::new(cells),
            block_acc: vec![[0.0; 4]; cells],
            block_start: 0.0,
            rng: Rng::new(0),
            rule: R::from_params(&params),
            params,
            potential,
        }
    }
}

#[cfg(test)]
mod checkpoint_tests {
    use super::*;
    use crate::collision::DeltaRule;

    #[test]
    fn checkpoint_continuation_is_bit_for_bit() {
        let grid = CellGrid::new(30.0, 12.0, 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |x, y| {
            -2.0 * ((x / 30.0 * std::f64::consts::TAU).cos()
                + (y / 12.0 * std::f64::consts::TAU).cos())
        })
        .unwrap();
        let params = Params {
            alpha: 0.85,
            delta: 0.1643,
            mass: 1.0,
            diameter: 1.0,
            block: 7.0,
        };
        let mut a: Simulation = Simulation::random(params, pot, 40, 1.0, 42).unwrap();
        a.start_measuring();
        let mut b = a.clone();
        a.run(2000.0, |_| false);
        b.run(1000.0, |_| false);
        let mut c: Simulation = Simulation::from_bytes(&b.to_bytes()).unwrap();
        c.run(1000.0, |_| false);
        assert_eq!(a.to_bytes(), c.to_bytes());
        assert!(Simulation::<DeltaRule>::from_bytes(b"not a checkpoint").is_err());
    }

    #[test]
    fn damaged_checkpoints_are_refused_with_their_reason() {
        let grid = CellGrid::new(20.0, 8.0, 1.0, 1.0).unwrap();
        let pot =
            CellPotential::from_fn(grid, |x, _| -(x / 20.0 * std::f64::consts::TAU).cos()).unwrap();
        let params = Params {
            alpha: 0.9,
            delta: 0.1,
            mass: 1.0,
            diameter: 1.0,
            block: 5.0,
        };
        let mut sim: Simulation = Simulation::random(params, pot, 10, 1.0, 3).unwrap();
        sim.start_measuring();
        sim.run(50.0, |_| false);
        let good = sim.to_bytes();
        assert!(Simulation::<DeltaRule>::from_bytes(&good).is_ok());
        let err = |b: &[u8]| Simulation::<DeltaRule>::from_bytes(b).unwrap_err();
        assert_eq!(
            err(&good[..good.len() - 3]),
            SetupError::CheckpointTruncated
        );
        assert_eq!(err(b"GFMDCKP"), SetupError::CheckpointForeign);
        let mut foreign = good.clone();
        foreign[0] = b'X';
        assert_eq!(err(&foreign), SetupError::CheckpointForeign);
        let mut version = good.clone();
        version[8..16].copy_from_slice(&(CHECKPOINT_FORMAT + 1).to_le_bytes());
        assert_eq!(
            err(&version),
            SetupError::CheckpointVersion {
                found: CHECKPOINT_FORMAT + 1,
                expected: CHECKPOINT_FORMAT
            }
        );
        let mut longer = good.clone();
        longer.extend_from_slice(&[0; 8]);
        assert_eq!(err(&longer).kind(), "checkpoint_corrupt");
        // alpha (the 4th f64 after magic and format) set outside (0, 1]
        let mut bad_alpha = good.clone();
        bad_alpha[40..48].copy_from_slice(&1.5f64.to_le_bytes());
        assert_eq!(err(&bad_alpha).kind(), "checkpoint_corrupt");
        // no byte flip anywhere may panic: it is refused or it restores
        for k in (16..good.len()).step_by(97) {
            let mut b = good.clone();
            b[k] ^= 0x5a;
            let _ = Simulation::<DeltaRule>::from_bytes(&b);
        }
    }
}
