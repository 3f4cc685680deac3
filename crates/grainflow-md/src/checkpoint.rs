//! Checkpoints: the complete engine state as bytes, restored bit for bit.
//!
//! Layout (little-endian u64 / f64 words): magic, format, dimension D, the box lengths
//! (D), the cell side, the parameters, the potential's cell values, then per particle
//! the positions axis by axis, the velocities axis by axis, the local clocks, the
//! accumulation clocks, cells, trajectory counters, cell lists, scheduled events, the
//! scalars, counters, per-cell totals, block squares and open-block integrals and the RNG,
//! then the obstacle (a presence word; if present its centre, radius, surface rule and
//! the impulses it has received, and since format 8 the wall temperature and the energy
//! given the wall), the collisional transfer per slab (formats >= 7) and the wall layer
//! (format 8: a presence word, its spheres, theta bins and sums). Format 5 also stores the block sums (now derived from
//! the totals: read and dropped); format 4 is 5 without the obstacle section; format 3
//! (written by the 2D-only engine) also lacks the dimension word. All are read.

use crate::collision::CollisionRule;
use crate::error::CheckpointError;
use crate::event_tree::{FACE_BASE, NONE, OBSTACLE};
use crate::grid::{CellGrid, CellPotential};
use crate::measure::{Accumulators, Counts};
use crate::obstacle::{HeldObstacle, Obstacle, ObstacleImpulse, SurfaceRule};
use crate::params::{check_obstacle, check_params, Params};
use crate::rng::Rng;
use crate::sim::Simulation;

fn corrupt(what: &str) -> CheckpointError {
    CheckpointError::Corrupt(what.to_string())
}

/// Format tag of `Simulation::to_bytes`; bump when the layout changes.
pub const CHECKPOINT_FORMAT: u64 = 8;
/// Formats `from_bytes` reads: 3 (2D only, no dimension word), 4 (no obstacle), 5 (stored
/// block sums) and the current one.
pub const READABLE_CHECKPOINT_FORMATS: [u64; 6] = [3, 4, 5, 6, 7, CHECKPOINT_FORMAT];
/// Face codes of format 3 started here (the 2D engine had four faces).
const FORMAT3_FACE_BASE: u32 = u32::MAX - 3;
const MAGIC: &[u8; 8] = b"GFMDCKPT";

struct Writer(Vec<u8>);
impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: impl ExactSizeIterator<Item = f64>) {
        self.u64(v.len() as u64);
        for x in v {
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
    fn u64(&mut self) -> Result<u64, CheckpointError> {
        let end = self.1 + 8;
        let b = self.0.get(self.1..end).ok_or(CheckpointError::Truncated)?;
        self.1 = end;
        Ok(u64::from_le_bytes(b.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, CheckpointError> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// A length word, refused before allocating if the rest of the bytes cannot hold it.
    fn len(&mut self) -> Result<usize, CheckpointError> {
        let n = self.u64()?;
        if n > ((self.0.len() - self.1) / 8) as u64 {
            return Err(CheckpointError::Truncated);
        }
        Ok(n as usize)
    }
    fn f64s(&mut self) -> Result<Vec<f64>, CheckpointError> {
        let n = self.len()?;
        (0..n).map(|_| self.f64()).collect()
    }
    fn u64s(&mut self) -> Result<Vec<u64>, CheckpointError> {
        let n = self.len()?;
        (0..n).map(|_| self.u64()).collect()
    }
    /// Magic and format, and the dimension they imply.
    fn header(&mut self) -> Result<(u64, usize), CheckpointError> {
        if self.0.len() < 8 || &self.0[..8] != MAGIC {
            return Err(CheckpointError::Foreign);
        }
        self.1 = 8;
        let format = self.u64()?;
        if !READABLE_CHECKPOINT_FORMATS.contains(&format) {
            return Err(CheckpointError::Version {
                found: format,
                expected: CHECKPOINT_FORMAT,
            });
        }
        let dim = if format == 3 { 2 } else { self.u64()? };
        if !(1..=3).contains(&dim) {
            return Err(corrupt(&format!("a dimension of {dim}")));
        }
        Ok((format, dim as usize))
    }
}

/// The dimension of the simulation a checkpoint holds (magic and format checked), so
/// that a caller can pick the engine type before restoring it.
pub fn checkpoint_dimension(bytes: &[u8]) -> Result<usize, CheckpointError> {
    Reader(bytes, 0).header().map(|(_, dim)| dim)
}

impl<const D: usize, R: CollisionRule> Simulation<D, R> {
    /// The complete state (parameters, potential, particles, local clocks, scheduled
    /// events, accumulators, counters, RNG) as bytes: `from_bytes` restores it exactly,
    /// so that a run continued from a checkpoint is bit-for-bit the uninterrupted run.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer(Vec::new());
        w.0.extend_from_slice(MAGIC);
        w.u64(CHECKPOINT_FORMAT);
        w.u64(D as u64);
        let g = self.geo;
        for v in g.lengths.into_iter().chain([
            g.h,
            self.params.alpha,
            self.params.delta,
            self.params.mass,
            self.params.diameter,
            self.params.block,
        ]) {
            w.f64(v);
        }
        w.f64s(self.potential.values().iter().copied());
        let p = &self.particles;
        for k in 0..D {
            w.f64s(p.iter().map(|q| q.r[k]));
        }
        for k in 0..D {
            w.f64s(p.iter().map(|q| q.v[k]));
        }
        w.f64s(p.iter().map(|q| q.t));
        let b = &self.book;
        w.f64s(p.iter().map(|q| q.acc_t));
        w.u64s(p.iter().map(|q| q.cell as u64));
        w.u64s(b.iter().map(|q| q.traj));
        w.u64s(self.head.iter().map(|&v| v as u64));
        w.u64s(p.iter().map(|q| q.next as u64));
        w.u64s(b.iter().map(|q| q.prev as u64));
        w.u64s(b.iter().map(|q| q.partner as u64));
        w.u64s(b.iter().map(|q| q.partner_traj));
        w.f64s(self.events.leaf_times(self.n).into_iter());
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
        let quantities = Accumulators::<D>::QUANTITIES;
        for q in 0..quantities {
            w.f64s(self.acc.quantity(q).iter().copied());
        }
        for q in 0..quantities {
            w.f64s(self.acc.block_m2[q].iter().map(|&v| v as f64));
            w.f64s(self.block_acc.iter().skip(q).step_by(quantities).copied());
        }
        for v in self.rng.s {
            w.u64(v);
        }
        match &self.obstacle {
            None => w.u64(0),
            Some(held) => {
                w.u64(1);
                let (ob, imp) = (held.obstacle, held.impulse);
                for v in ob.centre.into_iter().chain([ob.radius]) {
                    w.f64(v);
                }
                w.u64(ob.rule.code());
                for v in imp
                    .contact
                    .into_iter()
                    .chain(imp.potential)
                    .chain(imp.contact_torque)
                    .chain(imp.potential_torque)
                {
                    w.f64(v);
                }
                w.u64(imp.hits);
                // format 8: the wall temperature and the energy given to the wall
                w.f64(ob.temperature);
                w.f64(imp.energy);
            }
        }
        // format 7: the collisional transfer along axis 0 per slab, and whether it is summed
        w.u64(self.transfer_on as u64);
        for k in 0..D {
            w.f64s(self.transfer.stress[k].iter().copied());
        }
        w.f64s(self.transfer.heat.iter().copied());
        // format 8: the wall layer (presence; its spheres, theta bins and sums)
        match &self.wall_layer {
            None => w.u64(0),
            Some(layer) => {
                w.u64(1);
                w.f64s(layer.radii.iter().copied());
                w.u64(layer.n_theta as u64);
                w.f64s(layer.sums());
            }
        }
        w.0
    }

    /// Restore the state `to_bytes` wrote (in the current format or an older readable
    /// one), in four steps: `decode` the bytes, `upgrade` an older layout to the current
    /// one, `validate` the contents, `build` the simulation.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, CheckpointError> {
        let mut decoded = decode::<D>(bytes)?;
        upgrade(&mut decoded);
        Ok(build(validate(decoded)?))
    }
}

/// The parts of a checkpoint in the order they are stored, told apart as finely as the
/// checks of `validate` need: each check runs once the parts before it are read, so that
/// a file damaged early and cut short later is refused for its damage (as by a reader
/// that checks while it reads).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Part {
    /// box lengths, cell side, parameters
    Box,
    /// the potential's cell values
    Potential,
    /// positions, velocities, clocks, cells, trajectory counters, cell lists, events
    Particles,
    /// the per-cell totals of quantity q (the scalars and counters before q = 0)
    Totals(usize),
    /// the block statistics of quantity q
    Blocks(usize, BlockPart),
    /// the RNG, then the obstacle's presence, centre, radius and surface rule
    Obstacle,
    /// the impulses the obstacle has received
    Impulse,
    /// the collisional transfer per slab (format 7)
    Transfer,
    /// the wall layer (format 8)
    WallLayer,
    /// after the state: nothing is missing
    End,
}

/// The two halves of a quantity's block statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum BlockPart {
    /// the sums of the block means and of their squares (formats up to 5 only)
    Sums,
    /// the spread of the block means (format 6) and the open-block integrals
    Column,
}

/// A checkpoint's contents as `decode` read them, before any check.
struct Decoded<const D: usize> {
    /// the format the bytes were written in
    format: u64,
    /// the part the bytes ended in (`Part::End` if they hold the whole state): it and the
    /// parts after it are left empty
    missing: Part,
    lengths: [f64; D],
    cell_size: f64,
    params: Params,
    /// the potential's cell values
    values: Vec<f64>,
    /// per axis, the particles' coordinates and velocities
    positions: Vec<Vec<f64>>,
    velocities: Vec<Vec<f64>>,
    /// per particle: local clock, accumulation clock, cell, trajectory counter
    t: Vec<f64>,
    acc_t: Vec<f64>,
    cell: Vec<usize>,
    traj: Vec<u64>,
    /// the cell lists: per cell its first particle, per particle the next and the previous
    lists: Vec<Vec<u32>>,
    /// per particle its scheduled event: partner (a particle, a face or the obstacle),
    /// the partner's trajectory counter, time
    partner: Vec<u32>,
    partner_traj: Vec<u64>,
    times: Vec<f64>,
    /// now, epoch, block start, measured time, v2, v4
    scalars: [f64; 6],
    counts: Counts,
    blocks: u64,
    measuring: bool,
    /// per quantity, the per-cell totals
    totals: Vec<Vec<f64>>,
    /// formats up to 5: per quantity, the per-cell sums of the block means and of their
    /// squares
    block_sums: Vec<(Vec<f64>, Vec<f64>)>,
    /// per quantity, the per-cell spread of the block means (format 6; `upgrade` derives
    /// it for older ones) and the open-block integrals
    spread: Vec<Vec<f32>>,
    open_blocks: Vec<Vec<f64>>,
    rng: [u64; 4],
    obstacle: Option<StoredObstacle<D>>,
    /// format 7: per axis the stress sums, then the heat sums, per slab (empty before), and
    /// whether they are summed
    transfer: Vec<Vec<f64>>,
    transfer_on: bool,
    /// format 8: the wall layer's spheres, theta bins and sums, if one is measured
    wall_layer: Option<(Vec<f64>, u64, Vec<f64>)>,
    /// whether bytes follow the end of the state
    trailing: bool,
}

/// The obstacle section as stored (`rule` is the surface rule's code).
struct StoredObstacle<const D: usize> {
    centre: [f64; D],
    radius: f64,
    rule: u64,
    /// the wall temperature (format 8; 0 before)
    temperature: f64,
    impulse: ObstacleImpulse<D>,
}

impl<const D: usize> Decoded<D> {
    /// Whether the bytes held `part` whole: `Truncated` if not.
    fn need(&self, part: Part) -> Result<(), CheckpointError> {
        if self.missing > part {
            Ok(())
        } else {
            Err(CheckpointError::Truncated)
        }
    }

    /// Read the parts after the header in their order, marking each as missing until it
    /// is read whole; the reads fail only when the bytes run out.
    fn read(&mut self, r: &mut Reader) -> Result<(), CheckpointError> {
        self.missing = Part::Box;
        for l in self.lengths.iter_mut() {
            *l = r.f64()?;
        }
        self.cell_size = r.f64()?;
        self.params = Params {
            alpha: r.f64()?,
            delta: r.f64()?,
            mass: r.f64()?,
            diameter: r.f64()?,
            block: r.f64()?,
        };
        self.missing = Part::Potential;
        self.values = r.f64s()?;
        self.missing = Part::Particles;
        self.positions = (0..D).map(|_| r.f64s()).collect::<Result<_, _>>()?;
        self.velocities = (0..D).map(|_| r.f64s()).collect::<Result<_, _>>()?;
        self.t = r.f64s()?;
        self.acc_t = r.f64s()?;
        self.cell = r.u64s()?.into_iter().map(|c| c as usize).collect();
        self.traj = r.u64s()?;
        self.lists = (0..3)
            .map(|_| r.u64s().map(|v| v.into_iter().map(|x| x as u32).collect()))
            .collect::<Result<_, _>>()?;
        self.partner = r.u64s()?.into_iter().map(|p| p as u32).collect();
        self.partner_traj = r.u64s()?;
        self.times = r.f64s()?;
        self.missing = Part::Totals(0);
        for v in self.scalars.iter_mut() {
            *v = r.f64()?;
        }
        self.counts = Counts {
            collisions: r.u64()?,
            crossings: r.u64()?,
            reflections: r.u64()?,
            stale: r.u64()?,
        };
        self.blocks = r.u64()?;
        self.measuring = r.u64()? != 0;
        let quantities = Accumulators::<D>::QUANTITIES;
        for q in 0..quantities {
            self.missing = Part::Totals(q);
            self.totals.push(r.f64s()?);
        }
        for q in 0..quantities {
            if self.format <= 5 {
                self.missing = Part::Blocks(q, BlockPart::Sums);
                let sums = r.f64s()?;
                let squares = r.f64s()?;
                self.block_sums.push((sums, squares));
            }
            self.missing = Part::Blocks(q, BlockPart::Column);
            if self.format > 5 {
                // f32 values, written as f64
                self.spread
                    .push(r.f64s()?.into_iter().map(|v| v as f32).collect());
            }
            self.open_blocks.push(r.f64s()?);
        }
        self.missing = Part::Obstacle;
        for s in self.rng.iter_mut() {
            *s = r.u64()?;
        }
        if self.format >= 5 && r.u64()? != 0 {
            let mut centre = [0.0; D];
            for c in centre.iter_mut() {
                *c = r.f64()?;
            }
            let radius = r.f64()?;
            let rule = r.u64()?;
            let ob = self.obstacle.insert(StoredObstacle {
                centre,
                radius,
                rule,
                temperature: 0.0,
                impulse: ObstacleImpulse::default(),
            });
            self.missing = Part::Impulse;
            let impulse = &mut ob.impulse;
            for v in impulse
                .contact
                .iter_mut()
                .chain(impulse.potential.iter_mut())
                .chain(impulse.contact_torque.iter_mut())
                .chain(impulse.potential_torque.iter_mut())
            {
                *v = r.f64()?;
            }
            impulse.hits = r.u64()?;
            if self.format >= 8 {
                ob.temperature = r.f64()?;
                ob.impulse.energy = r.f64()?;
            }
        }
        if self.format >= 7 {
            self.missing = Part::Transfer;
            self.transfer_on = r.u64()? != 0;
            for _ in 0..=D {
                self.transfer.push(r.f64s()?);
            }
        }
        if self.format >= 8 {
            self.missing = Part::WallLayer;
            if r.u64()? != 0 {
                let radii = r.f64s()?;
                let n_theta = r.u64()?;
                let sums = r.f64s()?;
                self.wall_layer = Some((radii, n_theta, sums));
            }
        }
        self.missing = Part::End;
        Ok(())
    }
}

/// Step 1: the bytes as a `Decoded` record. Only the header is checked here (magic,
/// format, and the dimension against the engine's D); bytes that end early end the
/// record, whose `missing` part says where, for `validate` to report.
fn decode<const D: usize>(bytes: &[u8]) -> Result<Decoded<D>, CheckpointError> {
    let mut r = Reader(bytes, 0);
    let (format, dim) = r.header()?;
    if dim != D {
        return Err(CheckpointError::Dimension {
            found: dim,
            expected: D,
        });
    }
    let mut d = Decoded {
        format,
        missing: Part::Box,
        lengths: [0.0; D],
        cell_size: 0.0,
        params: Params {
            alpha: 0.0,
            delta: 0.0,
            mass: 0.0,
            diameter: 0.0,
            block: 0.0,
        },
        values: Vec::new(),
        positions: Vec::new(),
        velocities: Vec::new(),
        t: Vec::new(),
        acc_t: Vec::new(),
        cell: Vec::new(),
        traj: Vec::new(),
        lists: Vec::new(),
        partner: Vec::new(),
        partner_traj: Vec::new(),
        times: Vec::new(),
        scalars: [0.0; 6],
        counts: Counts::default(),
        blocks: 0,
        measuring: false,
        totals: Vec::new(),
        block_sums: Vec::new(),
        spread: Vec::new(),
        open_blocks: Vec::new(),
        rng: [0; 4],
        obstacle: None,
        transfer: Vec::new(),
        transfer_on: false,
        wall_layer: None,
        trailing: false,
    };
    match d.read(&mut r) {
        Ok(()) => d.trailing = r.1 != bytes.len(),
        Err(CheckpointError::Truncated) => {} // `missing` says where
        Err(e) => return Err(e),
    }
    Ok(d)
}

/// Step 2: an older format's record in the current layout. Format 3 (the 2D-only
/// engine) numbered the four faces from `FORMAT3_FACE_BASE`; formats up to 5 stored the
/// sums of the block means and of their squares, from which the spread follows with the
/// number of blocks (the sums stay in the record: `validate` checks their lengths).
/// Format 4 lacks only the obstacle section, which `decode` reads as absent.
fn upgrade<const D: usize>(d: &mut Decoded<D>) {
    if d.format == 3 {
        for p in d.partner.iter_mut().filter(|p| **p >= FORMAT3_FACE_BASE) {
            *p = FACE_BASE + (*p - FORMAT3_FACE_BASE);
        }
    }
    if d.format <= 5 {
        d.spread = d
            .block_sums
            .iter()
            .map(|(sums, squares)| Accumulators::<D>::spread_from_sums(d.blocks, sums, squares))
            .collect();
    }
}

/// A record `validate` accepted, with its potential and obstacle built.
struct Valid<const D: usize> {
    state: Decoded<D>,
    potential: CellPotential<D>,
    obstacle: Option<HeldObstacle<D>>,
    wall_layer: Option<crate::wall_layer::WallLayer<D>>,
}

/// Step 3: refuse a record that is cut short or contradicts itself, with the reason, so
/// that a damaged file fails here and never panics in the dynamics. The checks run in the
/// order of the parts they read (a cut is reported where it stops the reading).
fn validate<const D: usize>(mut d: Decoded<D>) -> Result<Valid<D>, CheckpointError> {
    d.need(Part::Box)?;
    let grid = CellGrid::new(d.lengths, d.cell_size, d.params.diameter)
        .map_err(|e| corrupt(&format!("its box: {e}")))?;
    d.need(Part::Potential)?;
    let potential = CellPotential::from_values(grid, std::mem::take(&mut d.values))
        .map_err(|e| corrupt(&format!("its potential: {e}")))?;
    d.need(Part::Particles)?;
    let n = d.t.len();
    let cells = potential.grid().n_cells();
    let per_particle = d
        .positions
        .iter()
        .chain(d.velocities.iter())
        .map(|v| v.len())
        .chain([
            d.acc_t.len(),
            d.cell.len(),
            d.traj.len(),
            d.lists[1].len(),
            d.lists[2].len(),
            d.partner.len(),
            d.partner_traj.len(),
            d.times.len(),
        ]);
    if per_particle.into_iter().any(|m| m != n) || d.lists[0].len() != cells {
        return Err(corrupt("arrays of inconsistent lengths"));
    }
    if d.cell.iter().any(|&c| c >= cells) {
        return Err(corrupt("a cell index outside the grid"));
    }
    if d.partner.iter().any(|&p| p as usize >= n && p < FACE_BASE) {
        return Err(corrupt("a collision partner that does not exist"));
    }
    if d.partner
        .iter()
        .any(|&p| p >= FACE_BASE && p - FACE_BASE >= 2 * D as u32 && p != OBSTACLE)
    {
        return Err(corrupt(
            "a scheduled crossing of a face that does not exist",
        ));
    }
    if d.lists
        .iter()
        .flatten()
        .any(|&k| k != NONE && k as usize >= n)
    {
        return Err(corrupt("a cell list naming a particle that does not exist"));
    }
    if d.times.iter().chain(&d.t).any(|v| v.is_nan() || *v < 0.0) {
        return Err(corrupt("a negative or undefined event time"));
    }
    check_params(&d.params, potential.grid())
        .map_err(|e| corrupt(&format!("its parameters: {e}")))?;
    let quantities = Accumulators::<D>::QUANTITIES;
    for q in 0..quantities {
        d.need(Part::Totals(q))?;
        if d.totals[q].len() != cells {
            return Err(corrupt("accumulators of inconsistent lengths"));
        }
    }
    for q in 0..quantities {
        if d.format <= 5 {
            d.need(Part::Blocks(q, BlockPart::Sums))?;
            let (sums, squares) = &d.block_sums[q];
            if sums.len() != cells || squares.len() != cells {
                return Err(corrupt("block arrays of inconsistent lengths"));
            }
        }
        d.need(Part::Blocks(q, BlockPart::Column))?;
        if d.open_blocks[q].len() != cells || d.spread[q].len() != cells {
            return Err(corrupt("block arrays of inconsistent lengths"));
        }
    }
    d.need(Part::Obstacle)?;
    let obstacle = match &d.obstacle {
        None => None,
        Some(stored) => {
            let rule = SurfaceRule::from_code(stored.rule)
                .ok_or_else(|| corrupt("an obstacle surface rule that does not exist"))?;
            let obstacle = Obstacle {
                centre: stored.centre,
                radius: stored.radius,
                rule,
                temperature: stored.temperature,
            };
            check_obstacle(&obstacle, potential.grid(), d.params.diameter)
                .map_err(|e| corrupt(&format!("its obstacle: {e}")))?;
            d.need(Part::Impulse)?;
            Some(HeldObstacle {
                obstacle,
                impulse: stored.impulse,
            })
        }
    };
    if obstacle.is_none() && d.partner.contains(&OBSTACLE) {
        return Err(corrupt(
            "a scheduled collision with an obstacle that does not exist",
        ));
    }
    if d.format >= 7 {
        d.need(Part::Transfer)?;
        let slabs = potential.grid().shape()[0];
        if d.transfer.len() != D + 1 || d.transfer.iter().any(|v| v.len() != slabs) {
            return Err(corrupt(
                "collisional transfer arrays of inconsistent lengths",
            ));
        }
    }
    let mut wall_layer = None;
    if d.format >= 8 {
        d.need(Part::WallLayer)?;
        if let Some((radii, n_theta, sums)) = &d.wall_layer {
            let Some(held) = &obstacle else {
                return Err(corrupt(
                    "a wall layer around an obstacle that does not exist",
                ));
            };
            let mut layer = crate::wall_layer::WallLayer::new(
                held.obstacle.centre,
                held.obstacle.radius,
                radii,
                *n_theta as usize,
            )
            .map_err(|e| corrupt(&format!("its wall layer: {e}")))?;
            if !layer.set_sums(sums) {
                return Err(corrupt("wall-layer sums of the wrong length"));
            }
            wall_layer = Some(layer);
        }
    }
    if d.trailing {
        return Err(corrupt("bytes after the end of the state"));
    }
    Ok(Valid {
        state: d,
        potential,
        obstacle,
        wall_layer,
    })
}

/// Step 4: the simulation in the exact state of a valid record: particles, cell lists
/// in their saved order (it decides the scan order, hence ties), scheduled events,
/// accumulators, counters, RNG, obstacle.
fn build<const D: usize, R: CollisionRule>(valid: Valid<D>) -> Simulation<D, R> {
    let Valid {
        state: d,
        potential,
        obstacle,
        wall_layer,
    } = valid;
    let Decoded {
        params,
        positions,
        velocities,
        t,
        acc_t,
        cell,
        traj,
        lists,
        partner,
        partner_traj,
        times,
        scalars,
        counts,
        blocks,
        measuring,
        totals,
        block_sums,
        spread,
        open_blocks,
        rng,
        transfer,
        transfer_on,
        ..
    } = d;
    drop(block_sums); // read into the spread by `upgrade`
    let mut sim = Simulation::empty(params, potential, t.len());
    for (i, p) in sim.particles.iter_mut().enumerate() {
        for k in 0..D {
            p.r[k] = positions[k][i];
            p.v[k] = velocities[k][i];
        }
        p.t = t[i];
        p.acc_t = acc_t[i];
    }
    for (i, &c) in cell.iter().enumerate() {
        sim.insert(i, c); // sets `cell` and the cell coordinates
        sim.book[i].traj = traj[i];
    }
    let mut lists = lists.into_iter();
    sim.head = lists.next().unwrap();
    for (i, next) in lists.next().unwrap().into_iter().enumerate() {
        sim.particles[i].next = next;
    }
    for (i, prev) in lists.next().unwrap().into_iter().enumerate() {
        sim.book[i].prev = prev;
    }
    let events: Vec<(f64, u32, u64)> = times
        .iter()
        .zip(partner.iter().zip(partner_traj.iter()))
        .map(|(&a, (&b, &c))| (a, b, c))
        .collect();
    sim.set_pending_events(&events);
    let [now, epoch, block_start, time, v2, v4] = scalars;
    sim.now = now;
    sim.epoch = epoch;
    sim.block_start = block_start;
    sim.acc.time = time;
    sim.acc.v2 = v2;
    sim.acc.v4 = v4;
    sim.counts = counts;
    sim.acc.blocks = blocks;
    sim.measuring = measuring;
    for (q, values) in totals.into_iter().enumerate() {
        *sim.acc.quantity_mut(q) = values;
    }
    let quantities = Accumulators::<D>::QUANTITIES;
    for (q, (spread, column)) in spread.into_iter().zip(open_blocks).enumerate() {
        sim.acc.block_m2[q] = spread;
        for (c, v) in column.into_iter().enumerate() {
            sim.block_acc[c * quantities + q] = v;
        }
    }
    sim.rng = Rng { s: rng };
    sim.obstacle = obstacle;
    if transfer.len() == D + 1 {
        // format 7 (older formats measured none: the new simulation's zeros stay)
        let mut arrays = transfer.into_iter();
        for k in 0..D {
            sim.transfer.stress[k] = arrays.next().unwrap();
        }
        sim.transfer.heat = arrays.next().unwrap();
    }
    sim.transfer_on = transfer_on;
    sim.wall_layer = wall_layer;
    sim
}

#[cfg(test)]
mod checkpoint_tests {
    use super::*;
    use crate::collision::DeltaRule;
    use std::f64::consts::TAU;

    fn params(block: f64) -> Params {
        Params {
            alpha: 0.85,
            delta: 0.1643,
            mass: 1.0,
            diameter: 1.0,
            block,
        }
    }

    #[test]
    fn checkpoint_continuation_is_bit_for_bit() {
        let grid = CellGrid::new([30.0, 12.0], 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |[x, y]| {
            -2.0 * ((x / 30.0 * TAU).cos() + (y / 12.0 * TAU).cos())
        })
        .unwrap();
        let mut a: Simulation = Simulation::random(params(7.0), pot, 40, 1.0, 42).unwrap();
        a.start_measuring();
        a.measure_transfer(true);
        let mut b = a.clone();
        a.run(2000.0, |_| false);
        b.run(1000.0, |_| false);
        let mut c: Simulation = Simulation::from_bytes(&b.to_bytes()).unwrap();
        assert_eq!(c.transfer(), b.transfer()); // format 7 keeps the collisional transfer
        c.run(1000.0, |_| false);
        assert_eq!(a.to_bytes(), c.to_bytes());
        assert!(c.transfer().stress[0].iter().sum::<f64>() > 0.0);
        assert!(Simulation::<2, DeltaRule>::from_bytes(b"not a checkpoint").is_err());
    }

    #[test]
    fn a_checkpoint_with_an_obstacle_continues_bit_for_bit() {
        use crate::obstacle::{Obstacle, SurfaceRule};
        let l = [14.0; 3];
        let grid = CellGrid::new(l, 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |r| {
            let d: f64 = r.iter().map(|x| (x - 7.0) * (x - 7.0)).sum::<f64>().sqrt();
            (-d / 3.0).exp() * (1.0 + (r[2] - 7.0) / d.max(1e-9))
        })
        .unwrap();
        let ob = Obstacle {
            centre: [7.0; 3],
            radius: 3.0,
            rule: SurfaceRule::BounceBack,
            temperature: 0.0,
        };
        let mut a: Simulation<3> =
            Simulation::random_around(params(5.0), pot, 120, 1.0, 4, Some(ob)).unwrap();
        a.start_measuring();
        let mut b = a.clone();
        a.run(600.0, |_| false);
        b.run(250.0, |_| false);
        let mut c: Simulation<3> = Simulation::from_bytes(&b.to_bytes()).unwrap();
        c.run(350.0, |_| false);
        assert_eq!(a.to_bytes(), c.to_bytes());
        assert!(a.obstacle().unwrap().impulse.hits > 100);
        assert_eq!(a.obstacle(), c.obstacle());
    }

    #[test]
    fn three_dimensional_checkpoint_continuation_is_bit_for_bit() {
        let l = [10.0, 8.0, 6.0];
        let grid = CellGrid::new(l, 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |r| {
            -(0..3).map(|k| (r[k] / l[k] * TAU).cos()).sum::<f64>()
        })
        .unwrap();
        let mut a: Simulation<3> = Simulation::random(params(5.0), pot, 60, 1.0, 8).unwrap();
        a.start_measuring();
        let mut b = a.clone();
        a.run(1500.0, |_| false);
        b.run(700.0, |_| false);
        let bytes = b.to_bytes();
        assert_eq!(checkpoint_dimension(&bytes), Ok(3));
        let mut c: Simulation<3> = Simulation::from_bytes(&bytes).unwrap();
        c.run(800.0, |_| false);
        assert_eq!(a.to_bytes(), c.to_bytes());
        assert!(a.counts().crossings > 1000 && a.measured().blocks > 100);
        // the wrong engine type for these bytes is a typed error, not garbage
        assert_eq!(
            Simulation::<2>::from_bytes(&bytes).unwrap_err(),
            CheckpointError::Dimension {
                found: 3,
                expected: 2
            }
        );
    }

    /// The engine bytes of a checkpoint file written by grainflow's Python layer (a JSON
    /// header line, then the bytes).
    fn fixture_body(file: &[u8]) -> &[u8] {
        &file[file.iter().position(|&b| b == b'\n').unwrap() + 1..]
    }

    /// A fixture restored and run for 100 x 0.6 time units, with its event counts
    /// (collisions, crossings, reflections, stale) checked against the recorded ones.
    fn continued_fixture(file: &[u8], counts: (u64, u64, u64, u64)) -> Simulation {
        let mut sim: Simulation = Simulation::from_bytes(fixture_body(file)).unwrap();
        for _ in 0..100 {
            sim.run(0.6, |_| false);
        }
        let c = sim.counts();
        assert_eq!((c.collisions, c.crossings, c.reflections, c.stale), counts);
        sim
    }

    #[test]
    fn a_format_3_checkpoint_of_the_2d_only_engine_still_loads_and_runs() {
        // written by grainflow's Python layer: a JSON header line, then the engine bytes
        let file = include_bytes!("../../../tests/data/md_checkpoint_format3.ckpt");
        assert_eq!(checkpoint_dimension(fixture_body(file)), Ok(2));
        // continued by 60 time units, as recorded next to the file (tests/data/*.json)
        let sim = continued_fixture(file, (2278, 5059, 1300, 430));
        assert_eq!(sim.n(), 30);
        // and it is written back in the current format, which restores to the same state
        let again: Simulation = Simulation::from_bytes(&sim.to_bytes()).unwrap();
        assert_eq!(again.to_bytes(), sim.to_bytes());
    }

    #[test]
    fn a_format_5_checkpoint_continues_with_its_block_sums_derived_from_the_totals() {
        // format 5 stored the block sums; the file (30 disks, an obstacle, 17 closed
        // blocks of 5 and an open one) and the numbers below are from that engine
        let file = include_bytes!("../../../tests/data/md_checkpoint_format5.ckpt");
        let sim = continued_fixture(file, (1861, 4470, 743, 363));
        assert!(sim.obstacle().is_some());
        let m = sim.measured();
        assert_eq!(m.blocks, 17);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        // the sum of the block means of the count is N per block exactly
        assert!(close(m.block_sum[0].iter().sum(), 510.0));
        // the squares come back through the f32 spread: to ~1e-7 of the spread
        let squares: f64 = m.block_sq[0].iter().sum();
        assert!(
            (squares - 192.88560432331838).abs() < 1e-6 * 192.9,
            "{squares}"
        );
        assert!(close(m.count.iter().sum(), 2625.0000000000646));
    }

    #[test]
    fn damaged_checkpoints_are_refused_with_their_reason() {
        let grid = CellGrid::new([20.0, 8.0], 1.0, 1.0).unwrap();
        let pot = CellPotential::from_fn(grid, |[x, _]| -(x / 20.0 * std::f64::consts::TAU).cos())
            .unwrap();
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
        assert!(Simulation::<2, DeltaRule>::from_bytes(&good).is_ok());
        let err = |b: &[u8]| Simulation::<2, DeltaRule>::from_bytes(b).unwrap_err();
        assert_eq!(err(&good[..good.len() - 3]), CheckpointError::Truncated);
        assert_eq!(err(b"GFMDCKP"), CheckpointError::Foreign);
        let mut foreign = good.clone();
        foreign[0] = b'X';
        assert_eq!(err(&foreign), CheckpointError::Foreign);
        let mut version = good.clone();
        version[8..16].copy_from_slice(&(CHECKPOINT_FORMAT + 1).to_le_bytes());
        assert_eq!(
            err(&version),
            CheckpointError::Version {
                found: CHECKPOINT_FORMAT + 1,
                expected: CHECKPOINT_FORMAT
            }
        );
        let mut longer = good.clone();
        longer.extend_from_slice(&[0; 8]);
        assert_eq!(err(&longer).code(), "checkpoint_corrupt");
        // alpha (after magic, format, dimension, lx, ly and h) set outside (0, 1]
        let mut bad_alpha = good.clone();
        bad_alpha[48..56].copy_from_slice(&1.5f64.to_le_bytes());
        assert_eq!(err(&bad_alpha).code(), "checkpoint_corrupt");
        // the dimension word: another engine's dimension, or none at all
        let mut three = good.clone();
        three[16..24].copy_from_slice(&3u64.to_le_bytes());
        assert_eq!(
            err(&three),
            CheckpointError::Dimension {
                found: 3,
                expected: 2
            }
        );
        let mut five = good.clone();
        five[16..24].copy_from_slice(&5u64.to_le_bytes());
        assert_eq!(err(&five).code(), "checkpoint_corrupt");
        // damage is reported before a cut after it (the checks run in the order of the
        // parts they read), a cut before it as a cut
        let mut bad_box = good.clone();
        bad_box[24..32].copy_from_slice(&(-1.0f64).to_le_bytes());
        assert!(matches!(
            err(&bad_box[..good.len() / 2]),
            CheckpointError::Corrupt(what) if what.starts_with("its box: lx must be")
        ));
        assert_eq!(
            err(&bad_alpha[..good.len() - 8]).to_string(),
            err(&bad_alpha).to_string()
        );
        assert_eq!(err(&bad_alpha[..40]), CheckpointError::Truncated);
        // a huge length word must not allocate: truncated
        let mut huge = good.clone();
        huge[88..96].copy_from_slice(&u64::MAX.to_le_bytes());
        assert_eq!(err(&huge), CheckpointError::Truncated);
        // no byte flip anywhere may panic: it is refused or it restores
        for k in (16..good.len()).step_by(97) {
            let mut b = good.clone();
            b[k] ^= 0x5a;
            let _ = Simulation::<2, DeltaRule>::from_bytes(&b);
        }
    }
}
