//! Set-up: an empty shell, a given state, random insertion (with or without the held
//! obstacle), and the restored event schedule of a checkpoint.

use super::cells::neighbour_offsets;
use super::*;
use crate::params::{check_obstacle, check_params};

impl<const D: usize, R: CollisionRule> Simulation<D, R> {
    /// An empty shell with the right sizes (no placement, no scheduling), for
    /// `with_state` and `from_bytes`.
    pub(crate) fn empty(params: Params, potential: CellPotential<D>, n: usize) -> Self {
        let grid = potential.grid().clone();
        let cells = grid.n_cells();
        Simulation {
            n,
            particles: memory::filled(
                n,
                Particle {
                    r: [0.0; D],
                    v: [0.0; D],
                    t: 0.0,
                    acc_t: 0.0,
                    cell: 0,
                    next: NONE,
                    w: 0.0,
                },
            ),
            book: memory::filled(
                n,
                Book {
                    cidx: [0; D],
                    prev: NONE,
                    partner: u32::MAX,
                    traj: 0,
                    partner_traj: 0,
                },
            ),
            head: memory::filled(cells, NONE),
            events: EventTree::new(n),
            geo: Geometry::of(&grid),
            neighbour_offsets: neighbour_offsets(&grid),
            now: 0.0,
            epoch: 0.0,
            counts: Counts::default(),
            measuring: false,
            acc: Accumulators::new(cells),
            block_acc: CacheAligned::zeros(cells * Accumulators::<D>::QUANTITIES),
            block_start: 0.0,
            rng: Rng::new(0),
            rule: R::from_params(&params),
            collapsed: false,
            ahead: NONE,
            obstacle: None,
            transfer: Transfer::new(grid.shape()[0]),
            transfer_on: false,
            wall_layer: None,
            params,
            potential,
        }
    }

    /// A simulation with given positions and velocities (positions must not overlap).
    pub fn with_state(
        params: Params,
        potential: CellPotential<D>,
        positions: Vec<[f64; D]>,
        velocities: Vec<[f64; D]>,
        rng: Rng,
    ) -> Result<Self, SetupError> {
        Self::with_state_around(params, potential, positions, velocities, rng, None)
    }

    /// `with_state` with an optional fixed obstacle (no particle may overlap it).
    pub fn with_state_around(
        params: Params,
        potential: CellPotential<D>,
        positions: Vec<[f64; D]>,
        velocities: Vec<[f64; D]>,
        rng: Rng,
        obstacle: Option<Obstacle<D>>,
    ) -> Result<Self, SetupError> {
        check_params(&params, potential.grid())?;
        if let Some(ob) = &obstacle {
            check_obstacle(ob, potential.grid(), params.diameter)?;
        }
        let n = positions.len();
        if velocities.len() != n {
            return Err(SetupError::bad(
                "positions",
                "positions and velocities must have equal lengths",
            ));
        }
        if let Some(bad) = positions
            .iter()
            .chain(velocities.iter())
            .find(|p| p.iter().any(|c| !c.is_finite()))
        {
            return Err(SetupError::bad(
                "positions",
                format!("positions and velocities must be finite, got {bad:?}"),
            ));
        }
        let grid = potential.grid().clone();
        let lengths = grid.lengths();
        let mut sim = Simulation::empty(params, potential, n);
        for (p, (r, v)) in sim
            .particles
            .iter_mut()
            .zip(positions.iter().zip(velocities))
        {
            p.r = std::array::from_fn(|k| r[k].rem_euclid(lengths[k]));
            p.v = v;
        }
        sim.rng = rng;
        for i in 0..n {
            let c = grid.flat(grid.cell_of(sim.particles[i].r));
            sim.insert(i, c);
        }
        if let Some((i, j)) = sim.find_overlap() {
            return Err(SetupError::Overlap { i, j });
        }
        if let Some(ob) = obstacle {
            let g = sim.geo;
            if let Some(i) = (0..n).find(|&i| {
                let d = g.separation(&ob.centre, &sim.particles[i].r);
                dot(&d, &d) < ob.radius * ob.radius * (1.0 - 1e-9)
            }) {
                return Err(SetupError::bad(
                    "positions",
                    format!("particle {i} lies inside the obstacle"),
                ));
            }
            sim.obstacle = Some(HeldObstacle {
                obstacle: ob,
                impulse: ObstacleImpulse::default(),
            });
        }
        for i in 0..n {
            sim.schedule(i);
        }
        Ok(sim)
    }

    /// The paper's initial state: uniform random non-overlapping positions, Gaussian
    /// velocities at temperature `t_init`, total momentum set to zero (in 2D also the
    /// angular momentum about the box centre, as in the paper's protocol), then
    /// rescaled to exactly `t_init`.
    pub fn random(
        params: Params,
        potential: CellPotential<D>,
        n: usize,
        t_init: f64,
        seed: u64,
    ) -> Result<Self, SetupError> {
        Self::random_around(params, potential, n, t_init, seed, None)
    }

    /// `random` with an optional fixed obstacle: positions are drawn outside it (the
    /// draws are those of `random`, with the ones inside the obstacle rejected).
    pub fn random_around(
        params: Params,
        potential: CellPotential<D>,
        n: usize,
        t_init: f64,
        seed: u64,
        obstacle: Option<Obstacle<D>>,
    ) -> Result<Self, SetupError> {
        check_params(&params, potential.grid())?;
        if let Some(ob) = &obstacle {
            check_obstacle(ob, potential.grid(), params.diameter)?;
        }
        if !(t_init.is_finite() && t_init > 0.0) {
            return Err(SetupError::bad(
                "t_init",
                format!("t_init must be positive, got {t_init}"),
            ));
        }
        let mut rng = Rng::new(seed);
        let lengths = potential.grid().lengths();
        let excluded = obstacle.map(|ob| (ob.centre, ob.radius));
        let positions = random_positions(&mut rng, lengths, params.diameter, n, excluded)?;
        let sd = (t_init / params.mass).sqrt();
        let mut v = vec![[0.0; D]; n];
        // axis by axis (all vx, then all vy, ...): the 2D engine's draw order
        for k in 0..D {
            for vi in v.iter_mut() {
                vi[k] = rng.normal() * sd;
            }
        }
        if n > 1 {
            remove_mean(&mut v);
            if D == 2 {
                // angular momentum about the box centre (positions in [0, L))
                let (cx, cy) = (lengths[0] / 2.0, lengths[1] / 2.0);
                let (mut lz, mut inertia) = (0.0, 0.0);
                for (r, vi) in positions.iter().zip(&v) {
                    let (rx, ry) = (r[0] - cx, r[1] - cy);
                    lz += rx * vi[1] - ry * vi[0];
                    inertia += rx * rx + ry * ry;
                }
                let omega = if inertia > 0.0 { lz / inertia } else { 0.0 };
                for (r, vi) in positions.iter().zip(v.iter_mut()) {
                    let (rx, ry) = (r[0] - cx, r[1] - cy);
                    vi[0] += omega * ry;
                    vi[1] -= omega * rx;
                }
                // the rotation removal keeps the total momentum only approximately: remove it again
                remove_mean(&mut v);
            }
            let ke: f64 = v.iter().map(|vi| dot(vi, vi)).sum::<f64>() * params.mass / 2.0;
            let target = t_init * n as f64 * D as f64 / 2.0; // D/2 N T
            if ke > 0.0 {
                let f = (target / ke).sqrt();
                for vi in v.iter_mut() {
                    for c in vi.iter_mut() {
                        *c *= f;
                    }
                }
            }
        }
        Simulation::with_state_around(params, potential, positions, v, rng, obstacle)
    }

    /// Replace the scheduled events (restoring a checkpoint).
    pub(crate) fn set_pending_events(&mut self, events: &[(f64, u32, u64)]) {
        for (i, &(time, partner, traj)) in events.iter().enumerate() {
            self.book[i].partner = partner;
            self.book[i].partner_traj = traj;
            self.events.set(i, time);
        }
    }
}

/// Random sequential insertion of n non-overlapping spheres of the given diameter, with
/// a bounded number of attempts (never hang) and a hash grid for O(1) overlap checks.
pub(super) fn random_positions<const D: usize>(
    rng: &mut Rng,
    lengths: [f64; D],
    diameter: f64,
    n: usize,
    excluded: Option<([f64; D], f64)>,
) -> Result<Vec<[f64; D]>, SetupError> {
    let s2 = diameter * diameter;
    let max_attempts = 1000 * n.max(1) + 10_000;
    let gshape: [usize; D] =
        std::array::from_fn(|k| ((lengths[k] / diameter).floor() as usize).max(1));
    let gcells: usize = gshape.iter().product();
    let hash_index = |idx: &[usize; D]| idx.iter().zip(&gshape).fold(0, |f, (i, g)| f * g + i);
    let mut hash: Vec<Vec<usize>> = vec![Vec::new(); gcells];
    let mut out: Vec<[f64; D]> = Vec::with_capacity(n);
    let mut attempts = 0;
    let block = 3usize.pow(D as u32);
    while out.len() < n {
        attempts += 1;
        if attempts > max_attempts {
            return Err(SetupError::TooDense {
                placed: out.len(),
                requested: n,
            });
        }
        let p: [f64; D] = std::array::from_fn(|k| rng.uniform() * lengths[k]);
        if let Some((centre, radius)) = excluded {
            let d: [f64; D] = std::array::from_fn(|k| {
                let r = p[k] - centre[k];
                r - lengths[k] * (r / lengths[k]).round()
            });
            if dot(&d, &d) < radius * radius * (1.0 + 1e-9) {
                continue; // inside the obstacle
            }
        }
        let home: [usize; D] =
            std::array::from_fn(|k| ((p[k] / lengths[k]) * gshape[k] as f64) as usize % gshape[k]);
        let overlaps = (0..block).any(|m| {
            let mut rest = m;
            let idx: [usize; D] = std::array::from_fn(|k| {
                let off = [gshape[k] - 1, 0, 1][rest % 3];
                rest /= 3;
                (home[k] + off) % gshape[k]
            });
            hash[hash_index(&idx)].iter().any(|&q| {
                let d: [f64; D] = std::array::from_fn(|k| {
                    let r = out[q][k] - p[k];
                    r - lengths[k] * (r / lengths[k]).round()
                });
                dot(&d, &d) < s2 * (1.0 + 1e-9)
            })
        });
        if !overlaps {
            hash[hash_index(&home)].push(out.len());
            out.push(p);
        }
    }
    Ok(out)
}

/// Subtract the mean velocity (sums in particle order, axis by axis).
pub(super) fn remove_mean<const D: usize>(v: &mut [[f64; D]]) {
    let n = v.len() as f64;
    for k in 0..D {
        let mean = v.iter().map(|vi| vi[k]).sum::<f64>() / n;
        for vi in v.iter_mut() {
            vi[k] -= mean;
        }
    }
}
