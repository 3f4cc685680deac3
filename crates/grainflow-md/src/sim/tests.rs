use super::*;
use crate::collision::Elastic;
use std::f64::consts::TAU;

fn params(alpha: f64, delta: f64, block: f64) -> Params {
    Params {
        alpha,
        delta,
        mass: 1.0,
        diameter: 1.0,
        block,
    }
}

fn setup(alpha: f64, delta: f64, w0: f64, n: usize, seed: u64) -> Simulation {
    setup_with(alpha, delta, w0, n, seed)
}

fn setup_with<R: CollisionRule>(
    alpha: f64,
    delta: f64,
    w0: f64,
    n: usize,
    seed: u64,
) -> Simulation<2, R> {
    let grid = CellGrid::new([40.0, 20.0], 1.0, 1.0).unwrap();
    let pot = CellPotential::from_fn(grid, |[x, y]| {
        -w0 * ((TAU * x / 40.0).cos() + (TAU * y / 20.0).cos())
    })
    .unwrap();
    Simulation::random(params(alpha, delta, 50.0), pot, n, 1.0, seed).unwrap()
}

/// A 3D box 12 x 10 x 8 with the three-mode potential of amplitude w0.
fn setup_3d<R: CollisionRule>(
    alpha: f64,
    delta: f64,
    w0: f64,
    n: usize,
    seed: u64,
) -> Simulation<3, R> {
    let l = [12.0, 10.0, 8.0];
    let grid = CellGrid::new(l, 1.0, 1.0).unwrap();
    let pot = CellPotential::from_fn(grid, |r| {
        -w0 * (0..3).map(|k| (TAU * r[k] / l[k]).cos()).sum::<f64>()
    })
    .unwrap();
    Simulation::random(params(alpha, delta, 20.0), pot, n, 1.0, seed).unwrap()
}

/// Elastic spheres in a 16^3 box around a held obstacle of contact radius 4 at the
/// centre, sourcing a Janus-like potential w0 e^{-r/4}(1 + cos theta) (0 inside).
fn setup_obstacle(
    rule: crate::obstacle::SurfaceRule,
    w0: f64,
    seed: u64,
) -> Simulation<3, Elastic> {
    let l = [16.0; 3];
    let c = [8.0; 3];
    let grid = CellGrid::new(l, 1.0, 1.0).unwrap();
    let pot = CellPotential::from_fn(grid, |r| {
        let d: [f64; 3] = std::array::from_fn(|k| r[k] - c[k]);
        let rr = dot(&d, &d).sqrt();
        if rr < 4.0 {
            0.0
        } else {
            w0 * (-rr / 4.0).exp() * (1.0 + d[2] / rr)
        }
    })
    .unwrap();
    let ob = Obstacle {
        centre: c,
        radius: 4.0,
        rule,
        temperature: 1.0,
    };
    Simulation::random_around(params(1.0, 0.0, 20.0), pot, 300, 1.0, seed, Some(ob)).unwrap()
}

#[test]
fn the_held_obstacle_takes_the_momentum_the_grains_lose_exactly() {
    use crate::obstacle::SurfaceRule;
    for rule in [SurfaceRule::BounceBack, SurfaceRule::Specular] {
        let mut s = setup_obstacle(rule, 1.5, 11);
        let (k0, u0) = s.energies();
        let p0 = s.momentum();
        s.run(300.0, |_| false);
        let held = *s.obstacle().unwrap();
        let imp = held.impulse;
        assert!(imp.hits > 500, "{rule:?}: {} hits", imp.hits);
        // Newton's third law: the grains' momentum change is minus all the obstacle got
        let p1 = s.momentum();
        for k in 0..3 {
            let balance = p1[k] - p0[k] + imp.contact[k] + imp.potential[k];
            assert!(balance.abs() < 1e-9, "{rule:?} axis {k}: {balance}");
        }
        assert!(imp.potential.iter().any(|v| v.abs() > 1.0)); // the potential does push
        let (k1, u1) = s.energies();
        assert!(
            ((k1 + u1) - (k0 + u0)).abs() < 1e-9 * (k0 + u0),
            "{rule:?}: energy"
        );
        // no grain inside, no overlap
        let r = s.positions();
        let g = s.geo;
        assert!(r.iter().all(|ri| {
            let d = g.separation(&held.obstacle.centre, ri);
            dot(&d, &d).sqrt() > 4.0 * (1.0 - 1e-9)
        }));
        assert!(s.find_overlap().is_none());
        // a specular surface exerts only normal impulses: no torque about the centre
        if rule == SurfaceRule::Specular {
            let scale = imp.contact.iter().map(|v| v.abs()).sum::<f64>() + imp.hits as f64;
            assert!(
                imp.contact_torque.iter().all(|t| t.abs() < 1e-9 * scale),
                "{:?}",
                imp.contact_torque
            );
        } else {
            assert!(imp.contact_torque.iter().any(|t| t.abs() > 1.0));
        }
    }
}

#[test]
fn an_obstacle_that_does_not_fit_or_lies_outside_is_refused() {
    use crate::obstacle::SurfaceRule;
    let grid = CellGrid::new([16.0; 3], 1.0, 1.0).unwrap();
    let pot = CellPotential::from_fn(grid, |_| 0.0).unwrap();
    for (centre, radius) in [([8.0; 3], 7.6), ([8.0, 8.0, 17.0], 2.0), ([8.0; 3], -1.0)] {
        let ob = Obstacle {
            centre,
            radius,
            rule: SurfaceRule::Specular,
            temperature: 0.0,
        };
        let err = Simulation::<3>::random_around(
            params(1.0, 0.0, 20.0),
            pot.clone(),
            10,
            1.0,
            1,
            Some(ob),
        );
        assert!(
            matches!(
                err,
                Err(SetupError::BadParameter {
                    name: "obstacle",
                    ..
                })
            ),
            "{centre:?} {radius}"
        );
    }
}

#[test]
fn initial_state_has_zero_momentum_and_exact_temperature() {
    let s = setup(0.85, 0.1643, 2.0, 200, 7);
    let [px, py] = s.momentum();
    assert!(px.abs() < 1e-12 && py.abs() < 1e-12);
    let (ke, _) = s.energies();
    assert!((ke / 200.0 - 1.0).abs() < 1e-12);
    assert!(s.find_overlap().is_none());
    let s3: Simulation<3> = setup_3d(0.85, 0.1643, 1.0, 300, 7);
    assert!(s3.momentum().iter().all(|p| p.abs() < 1e-12));
    // kinetic energy D/2 N T with D = 3
    assert!((s3.energies().0 / (1.5 * 300.0) - 1.0).abs() < 1e-12);
    assert!(s3.find_overlap().is_none());
}

#[test]
fn elastic_dynamics_in_a_potential_conserves_energy_and_never_overlaps() {
    let mut s = setup(1.0, 0.0, 2.0, 150, 3);
    let (k0, p0) = s.energies();
    let e0 = k0 + p0;
    for _ in 0..20 {
        s.run(50.0, |_| false);
        assert!(s.find_overlap().is_none());
    }
    let (k1, p1) = s.energies();
    assert!(
        ((k1 + p1) - e0).abs() < 1e-10 * e0.abs().max(k0),
        "energy {e0} -> {}",
        k1 + p1
    );
    assert!(s.counts.collisions > 1000 && s.counts.crossings > 1000 && s.counts.reflections > 0);
}

#[test]
fn elastic_dynamics_without_potential_conserves_energy_and_momentum() {
    // with W = 0 every crossing has dU = 0: only collisions change velocities, and an
    // elastic collision conserves both momentum and energy
    let mut s = setup(1.0, 0.0, 0.0, 150, 3);
    let mut s3: Simulation<3> = setup_3d(1.0, 0.0, 0.0, 200, 3);
    let (k0, k3) = (s.energies().0, s3.energies().0);
    s.run(1000.0, |_| false);
    s3.run(300.0, |_| false);
    for (p, k_before, k_after, collisions) in [
        (
            s.momentum().to_vec(),
            k0,
            s.energies().0,
            s.counts.collisions,
        ),
        (
            s3.momentum().to_vec(),
            k3,
            s3.energies().0,
            s3.counts.collisions,
        ),
    ] {
        assert!(p.iter().all(|c| c.abs() < 1e-11), "momentum {p:?}");
        assert!(((k_after - k_before) / k_before).abs() < 1e-12);
        assert!(collisions > 2000);
    }
    assert!(s.find_overlap().is_none() && s3.find_overlap().is_none());
}

#[test]
fn collisions_conserve_momentum_without_potential() {
    let mut s = setup(0.85, 0.1643, 0.0, 200, 11);
    s.run(200.0, |_| false);
    let [px, py] = s.momentum();
    assert!(
        px.abs() < 1e-10 && py.abs() < 1e-10,
        "momentum ({px}, {py})"
    );
    assert!(s.counts.collisions > 1000);
    assert!(s.find_overlap().is_none());
    let mut s3: Simulation<3> = setup_3d(0.85, 0.1643, 0.0, 300, 11);
    s3.run(100.0, |_| false);
    assert!(s3.momentum().iter().all(|c| c.abs() < 1e-10));
    assert!(s3.counts.collisions > 1000);
    assert!(s3.find_overlap().is_none());
}

#[test]
fn three_dimensional_elastic_gas_in_a_potential_conserves_energy() {
    let mut s: Simulation<3, Elastic> = setup_3d(1.0, 0.0, 1.5, 250, 5);
    let e0 = s.energies().0 + s.energies().1;
    for _ in 0..10 {
        s.run(40.0, |_| false);
        assert!(s.find_overlap().is_none());
    }
    let e1 = s.energies().0 + s.energies().1;
    assert!(((e1 - e0) / e0).abs() < 1e-11, "energy {e0} -> {e1}");
    let c = s.counts();
    assert!(c.collisions > 1000 && c.crossings > 10_000 && c.reflections > 100);
    // every particle is in the cell its position says
    let grid = s.grid().clone();
    for (i, r) in s.positions().iter().enumerate() {
        let expected = grid.flat(grid.cell_of(*r));
        // a particle sitting exactly on a face may be booked on either side
        if expected != s.particles[i].cell as usize {
            let u = s.local(i, &s.particles[i].at(s.now));
            assert!(u.iter().any(|&x| x.abs() < 1e-9 || (x - 1.0).abs() < 1e-9));
        }
    }
}

#[test]
fn an_inelastic_collapse_stops_the_run() {
    // alpha = 0.3 without injection in a deep potential: disks pile into the wells and
    // the collision rate diverges; the run must stop instead of hanging
    let mut s = setup(0.3, 0.0, 2.0, 300, 5);
    let mut total = 0.0;
    while !s.collapsed() && total < 1e5 {
        s.run(100.0, |_| false);
        total += 100.0;
    }
    assert!(s.collapsed(), "no collapse detected in {total} time units");
    // a driven gas is never flagged
    let mut d = setup(0.85, 0.1643, 2.0, 300, 5);
    d.run(500.0, |_| false);
    assert!(!d.collapsed());
}

#[test]
fn measured_totals_are_the_sums_of_the_measured_arrays() {
    let mut sim = setup(0.9, 0.1, 1.0, 60, 8);
    sim.start_measuring();
    sim.run(123.4, |_| false); // two closed blocks of 50 and an open one
    let (m, t) = (sim.measured(), sim.measured_totals());
    assert_eq!((t.blocks, t.time), (m.blocks, m.time));
    assert!((t.v2 - m.v2).abs() <= 1e-14 * m.v2 && (t.v4 - m.v4).abs() <= 1e-14 * m.v4);
    for q in 0..Accumulators::<2>::QUANTITIES {
        let total: f64 = m.quantity(q).iter().sum();
        let scale = m.quantity(q).iter().map(|v| v.abs()).sum::<f64>();
        assert!((t.sums[q] - total).abs() <= 1e-12 * scale, "quantity {q}");
    }
    // the count integral is N times the measured time
    assert!((t.sums[0] - 60.0 * t.time).abs() < 1e-9 * t.sums[0]);
}

/// The block sums `measured` derives (total / block length) are the sums of the block
/// means taken block by block, and the block squares their squares.
#[test]
fn derived_block_sums_are_the_sums_of_the_block_means() {
    let mut sim = setup(0.9, 0.1, 1.0, 60, 4); // blocks of 50
    sim.run(20.0, |_| false);
    sim.start_measuring();
    let cells = sim.grid().n_cells();
    let q_count = Accumulators::<2>::QUANTITIES;
    let mut previous = vec![vec![0.0; cells]; q_count];
    let mut sums = vec![vec![0.0; cells]; q_count];
    let mut squares = vec![vec![0.0; cells]; q_count];
    for _ in 0..6 {
        sim.run(50.0, |_| false);
        let m = sim.measured();
        for q in 0..q_count {
            for c in 0..cells {
                let mean = (m.quantity(q)[c] - previous[q][c]) / 50.0;
                sums[q][c] += mean;
                squares[q][c] += mean * mean;
                previous[q][c] = m.quantity(q)[c];
            }
        }
    }
    let m = sim.measured();
    assert_eq!(m.blocks, 6);
    // the sums exactly (to rounding); the spread sum m^2 - (sum m)^2 / B, what the
    // error bars are made of, to the f32 precision it is kept in
    let b = 6.0;
    let mut worst: f64 = 0.0;
    for q in 0..q_count {
        for c in 0..cells {
            let scale = 1e-10 * (1.0 + sums[q][c].abs());
            assert!(
                (m.block_sum[q][c] - sums[q][c]).abs() < scale,
                "sum q {q} cell {c}"
            );
            let spread = squares[q][c] - sums[q][c] * sums[q][c] / b;
            let got = m.block_sq[q][c] - m.block_sum[q][c] * m.block_sum[q][c] / b;
            let error =
                (got - spread).abs() / (spread.abs() + 1e-12 * squares[q][c].abs() + 1e-300);
            worst = worst.max(error);
        }
    }
    assert!(worst < 1e-5, "spread off by {worst:e} of itself");
}

#[test]
fn both_instruction_sets_make_the_same_trajectories_bit_for_bit() {
    use crate::isa::{available, Isa};
    if !available(Isa::X86V3) {
        eprintln!("no x86-64-v3 on this CPU: only the baseline loop exists here");
        return;
    }
    // the same measuring run with each loop: (events, the two end states)
    fn both<const D: usize, R: CollisionRule>(
        start: Simulation<D, R>,
        duration: f64,
    ) -> (u64, Simulation<D, R>, Simulation<D, R>) {
        let (mut a, mut b) = (start.clone(), start);
        a.start_measuring();
        b.start_measuring();
        let ea = a.run_with(Isa::Baseline, duration, |_| false);
        let eb = b.run_with(Isa::X86V3, duration, |_| false);
        assert_eq!((ea, a.counts()), (eb, b.counts()));
        assert_eq!(a.to_bytes(), b.to_bytes());
        (ea, a, b)
    }
    // 2D in the two-mode well (crossings, reflections, collisions), and 3D around a
    // held obstacle with its impulses
    let (events, _, _) = both(setup(0.85, 0.1643, 2.0, 100, 7), 1000.0);
    assert!(events > 100_000, "{events} events");
    let obstacle = setup_obstacle(crate::obstacle::SurfaceRule::BounceBack, 3.0, 5);
    let (events, a, b) = both(obstacle, 100.0);
    assert!(events > 10_000, "{events} events");
    assert_eq!(a.obstacle(), b.obstacle());
}

#[test]
fn deterministic() {
    let mut a = setup(0.85, 0.1643, 2.0, 100, 5);
    let mut b = setup(0.85, 0.1643, 2.0, 100, 5);
    a.run(300.0, |_| false);
    b.run(300.0, |_| false);
    assert_eq!(a.velocities(), b.velocities());
    assert_eq!(a.positions(), b.positions());
    let mut a3: Simulation<3> = setup_3d(0.85, 0.1643, 1.0, 100, 5);
    let mut b3: Simulation<3> = setup_3d(0.85, 0.1643, 1.0, 100, 5);
    a3.run(100.0, |_| false);
    b3.run(100.0, |_| false);
    assert_eq!(a3.to_bytes(), b3.to_bytes());
}

#[test]
fn long_runs_rebase_the_time_origin() {
    let mut s = setup(0.85, 0.1643, 2.0, 60, 9);
    s.run(3000.0, |_| false);
    assert!(s.now <= REBASE_INTERVAL && (s.time() - 3000.0).abs() < 1e-9);
    assert!(s.find_overlap().is_none());
}

#[test]
fn the_elastic_rule_is_the_delta_rule_at_alpha_1_delta_0_bit_for_bit() {
    let mut delta: Simulation = setup_with(1.0, 0.0, 1.0, 150, 4);
    let mut elastic: Simulation<2, Elastic> = setup_with(1.0, 0.0, 1.0, 150, 4);
    let e0: f64 = elastic.energies().0 + elastic.energies().1;
    delta.run(500.0, |_| false);
    elastic.run(500.0, |_| false);
    assert_eq!(delta.to_bytes(), elastic.to_bytes());
    let e1 = elastic.energies().0 + elastic.energies().1;
    assert!(
        ((e1 - e0) / e0).abs() < 1e-12,
        "energy drift {}",
        (e1 - e0) / e0
    );
    assert!(elastic.counts().collisions > 1000);
}

#[test]
fn the_neighbourhood_is_the_periodic_block_of_cells_in_order() {
    let s2 = setup(0.85, 0.1643, 0.0, 10, 1);
    for i in 0..s2.n {
        let mut cells = Vec::new();
        s2.for_each_neighbour_cell(i, |c| cells.push(c));
        let [x, y] = s2.book[i].cidx.map(|v| v as usize);
        let [nx, ny] = s2.grid().shape();
        let want: Vec<usize> = [(x + nx - 1) % nx, x, (x + 1) % nx]
            .into_iter()
            .flat_map(|a| [(y + ny - 1) % ny, y, (y + 1) % ny].map(|b| a * ny + b))
            .collect();
        assert_eq!(cells, want, "axis 0 outermost, c - 1, c, c + 1");
    }
    let s: Simulation<3> = setup_3d(0.85, 0.1643, 0.0, 10, 1);
    let grid = s.grid().clone();
    for i in 0..s.n {
        let mut cells = Vec::new();
        s.for_each_neighbour_cell(i, |c| cells.push(c));
        let len = cells.len();
        assert_eq!(len, 27);
        let mut sorted = cells[..len].to_vec();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 27, "distinct cells");
        let home = grid.unflat(s.particles[i].cell as usize);
        for &c in &cells[..len] {
            let idx = grid.unflat(c);
            for k in 0..3 {
                let n = grid.shape()[k];
                let d = (idx[k] + n - home[k]) % n;
                assert!(d == 0 || d == 1 || d == n - 1);
            }
        }
    }
}

/// The gas momentum along the axis inside each control sphere.
fn momentum_inside<R: CollisionRule>(
    s: &Simulation<3, R>,
    centre: &[f64; 3],
    radii: &[f64],
) -> Vec<f64> {
    let (r, v) = (s.positions(), s.velocities());
    radii
        .iter()
        .map(|&rc| {
            r.iter()
                .zip(&v)
                .filter(|(ri, _)| {
                    let d = s.geo.separation(centre, ri);
                    dot(&d, &d) < rc * rc
                })
                .map(|(_, vi)| s.params.mass * vi[2])
                .sum()
        })
        .collect()
}

#[test]
fn the_wall_layer_closes_the_momentum_balance_of_every_control_sphere_exactly() {
    use crate::obstacle::SurfaceRule;
    use crate::wall_layer::{COLLISIONAL_FLUX, KINETIC_FLUX, WALL};
    for rule in [SurfaceRule::BounceBack, SurfaceRule::Specular] {
        let mut s = setup_obstacle(rule, 1.5, 13);
        s.run(20.0, |_| false);
        s.start_measuring();
        let radii = [4.5, 5.0, 6.0, 7.0, 7.1];
        let n_theta = 6;
        s.measure_wall_layer(&radii, n_theta).unwrap();
        let centre = s.obstacle().unwrap().obstacle.centre;
        let before = momentum_inside(&s, &centre, &radii);
        s.run(200.0, |_| false);
        let after = momentum_inside(&s, &centre, &radii);
        let w = s.wall_layer().unwrap();
        let wall_z: f64 = (0..n_theta).map(|t| w.wall[t * WALL + 2]).sum();
        let hits: f64 = (0..n_theta).map(|t| w.wall[t * WALL + 4]).sum();
        assert!(hits > 500.0);
        let mut reaction = 0.0;
        for (c, _) in radii.iter().enumerate() {
            reaction += w.reaction[c * 3 + 2];
            let kin: f64 = (0..n_theta)
                .map(|t| w.kinetic_flux[(c * n_theta + t) * KINETIC_FLUX + 2])
                .sum();
            let coll: f64 = (0..n_theta)
                .map(|t| w.collisional_flux[(c * n_theta + t) * COLLISIONAL_FLUX + 2])
                .sum();
            assert!(coll.abs() > 0.0 && kin.abs() > 0.0);
            let balance = after[c] - before[c] + wall_z + reaction + kin + coll;
            assert!(
                balance.abs() < 1e-8,
                "{rule:?} sphere {c}: {balance} (kinetic {kin})"
            );
        }
        // the wall's impulses in the bins add up to the obstacle's own total... of this run
        // (the obstacle's totals also hold the 20 time units before)
        assert!(wall_z.abs() <= s.obstacle().unwrap().impulse.contact[2].abs() + 1e3);
        // spheres reaching the half-box planes are refused (a flight there is in two images)
        assert!(s.measure_wall_layer(&[5.0, 7.5], 4).is_err());
        // and a checkpoint keeps the wall layer
        let restored: Simulation<3, Elastic> = Simulation::from_bytes(&s.to_bytes()).unwrap();
        assert_eq!(restored.wall_layer(), s.wall_layer());
        s.measure_wall_layer(&radii, n_theta).unwrap();
    }
}

#[test]
fn a_diffuse_wall_at_the_gas_temperature_takes_no_energy_and_a_hotter_one_heats_the_gas() {
    use crate::obstacle::SurfaceRule;
    let mut gained = Vec::new();
    for temperature in [1.0, 3.0] {
        let mut s = setup_obstacle(SurfaceRule::Diffuse, 0.0, 17);
        s.obstacle.as_mut().unwrap().obstacle.temperature = temperature;
        let (k0, u0) = s.energies();
        s.run(300.0, |_| false);
        let (k1, u1) = s.energies();
        let imp = s.obstacle().unwrap().impulse;
        // the energy the grains lost is what the wall took: exact
        assert!(((k1 + u1) - (k0 + u0) + imp.energy).abs() < 1e-9 * (k0 + u0));
        gained.push(-imp.energy / imp.hits as f64);
        assert!(s.find_overlap().is_none());
    }
    // per hit: ~0 at the gas's own temperature (elastic gas at T = 1); at T_w = 3 the gas
    // heats towards the wall's temperature (2 (T_w - T) per hit at first, less as it warms)
    assert!(gained[0].abs() < 0.03, "{gained:?}");
    assert!(gained[1] > 0.1, "{gained:?}");
}
