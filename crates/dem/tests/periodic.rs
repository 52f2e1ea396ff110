//! The periodic, deformable cell (`dem::domain`) against analytic results:
//! a contact across the boundary is the same contact as inside the cell, an
//! elastic periodic gas conserves energy and momentum, affine deformation of a
//! contact-free cell leaves the fluctuating velocities at zero, the stress of
//! a compressed hexagonal lattice is √3 k_n δ / a, the constant-p servo holds
//! p₀ within 1 %, and the energy ledger closes: W − ΔU − ΔE_kin = D_fric +
//! D_damp within 1 %. Also: bitwise equal for 1 and 2 threads and across a
//! checkpoint, and clear errors for what the cell cannot do.

use dem::DemError;
use dem::contact::{Material, PairParams, PairTable, TangentialDamping, damping_ratio};
use dem::domain::{CellControl, Domain, PeriodicCell};
use dem::math::{Dim, Dim2, Dim3, Vector};
use dem::packing::{SizeDistribution, periodic_gas};
use dem::rng::Rng;
use dem::wall::Plane;
use dem::world::{MassModel, ParticleInit, World, WorldConfig};

const KN: f64 = 1000.0;
const P0: f64 = 1.0;

fn table(mu: f64, e: f64) -> PairTable {
    let mut t = PairTable::new(1);
    t.set(
        0,
        0,
        PairParams::linear(KN, 0.5 * KN, e, mu, TangentialDamping::None),
    );
    t
}

fn mat() -> Material {
    Material {
        density: 1.0,
        youngs_modulus: 1e9,
        poisson_ratio: 0.3,
    }
}

/// dt: 1/30 of the contact duration of the lightest pair.
fn dt_for(r_min: f64, e: f64) -> f64 {
    let m = std::f64::consts::PI * r_min * r_min;
    let z = damping_ratio(e);
    let w0 = (KN / (0.5 * m)).sqrt();
    std::f64::consts::PI / (w0 * (1.0 - z * z).sqrt()) / 30.0
}

fn periodic_world<D: Dim>(lengths: [f64; 3], mu: f64, e: f64, dt: f64) -> World<D> {
    let cfg = WorldConfig::<D> {
        dt,
        mass_model: if D::D == 2 {
            MassModel::Disk { thickness: 1.0 }
        } else {
            MassModel::Sphere
        },
        domain: Domain::Periodic(PeriodicCell::fixed(lengths)),
        skin: Some(0.2),
        ..Default::default()
    };
    World::new(cfg, table(mu, e), vec![mat()])
}

fn add<D: Dim>(w: &mut World<D>, id: u64, p: [f64; 3], v: [f64; 3], spin: f64, r: f64) {
    w.add_particle(ParticleInit {
        id,
        position: D::vec_from3(p),
        velocity: D::vec_from3(v),
        omega: D::angular_about([0.0, 0.0, 1.0], spin),
        radius: r,
        species: 0,
        tag: 0,
    });
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn contact_across_the_boundary_equals_the_same_contact_inside() {
    for shift in [[0.0, 0.0], [4.0, 0.0], [0.0, 4.0], [4.0, 4.0]] {
        // pair straddling the corner region when shifted by −4 (cell side 8)
        let run = |s: [f64; 2]| {
            let mut w = periodic_world::<Dim2>([8.0, 8.0, 0.0], 0.5, 0.5, 2e-3);
            let a = [4.0 - 0.6 - s[0], 4.0 - 0.3 - s[1], 0.0];
            let b = [4.0 + 0.5 - s[0], 4.0 + 0.2 - s[1], 0.0];
            let wrap = |p: [f64; 3]| [p[0].rem_euclid(8.0), p[1].rem_euclid(8.0), 0.0];
            add(&mut w, 1, wrap(a), [0.3, 0.1, 0.0], 0.4, 0.62);
            add(&mut w, 2, wrap(b), [-0.2, 0.05, 0.0], -0.3, 0.58);
            w.prepare().unwrap();
            let mut forces = vec![];
            for _ in 0..400 {
                w.step().unwrap();
                let p = w.particles();
                forces.push((p[0].velocity, p[0].omega, p[1].velocity, p[1].omega));
            }
            (forces, w.energy_ledger().unwrap())
        };
        let (inside, li) = run([0.0, 0.0]);
        let (across, la) = run(shift);
        assert!(
            inside.iter().any(|f| f.0 != [0.3, 0.1, 0.0]),
            "they touched"
        );
        for (a, b) in inside.iter().zip(&across) {
            for k in 0..2 {
                assert!((a.0[k] - b.0[k]).abs() < 1e-12, "{shift:?}: {a:?} vs {b:?}");
                assert!((a.2[k] - b.2[k]).abs() < 1e-12, "{shift:?}");
            }
            assert!((a.1[2] - b.1[2]).abs() < 1e-11 && (a.3[2] - b.3[2]).abs() < 1e-11);
        }
        assert!(rel(la.damping, li.damping) < 1e-9 && li.damping > 0.0);
        assert!((la.friction - li.friction).abs() < 1e-12);
    }
}

#[test]
fn contact_across_the_boundary_in_3d() {
    let run = |s: f64| {
        let mut w = periodic_world::<Dim3>([6.0, 6.0, 6.0], 0.5, 0.5, 2e-3);
        let wrap = |p: [f64; 3]| p.map(|c| c.rem_euclid(6.0));
        add(
            &mut w,
            1,
            wrap([3.0 - 0.6 - s, 3.0 - s, 3.0 - 0.1 - s]),
            [0.2, 0.0, 0.1],
            0.0,
            0.62,
        );
        add(
            &mut w,
            2,
            wrap([3.0 + 0.5 - s, 3.0 + 0.1 - s, 3.0 - s]),
            [-0.2, 0.0, 0.0],
            0.0,
            0.58,
        );
        w.prepare().unwrap();
        for _ in 0..300 {
            w.step().unwrap();
        }
        w.particles()
    };
    let (a, b) = (run(0.0), run(3.0));
    assert!(a[0].velocity != [0.2, 0.0, 0.1]);
    for (p, q) in a.iter().zip(&b) {
        for k in 0..3 {
            assert!((p.velocity[k] - q.velocity[k]).abs() < 1e-12);
            assert!((p.omega[k] - q.omega[k]).abs() < 1e-11);
        }
    }
}

/// A gas of `n` polydisperse disks (r̄ = 1) at area fraction `phi` with
/// random velocities of rms `speed`.
fn gas(n: usize, phi: f64, mu: f64, e: f64, speed: f64, seed: u64) -> World<Dim2> {
    let dist = SizeDistribution::TruncatedLognormal {
        mean: 1.0,
        std_over_mean: 0.25,
        r_min: 0.5,
        r_max: 2.0,
    };
    let mut rng = Rng::new(seed);
    let (lengths, parts) = periodic_gas(&dist, n, 2, phi, &mut rng);
    let mut w = periodic_world::<Dim2>(lengths, mu, e, dt_for(0.5, e));
    for (k, (p, r)) in parts.into_iter().enumerate() {
        let v = [speed * rng.normal(), speed * rng.normal(), 0.0];
        add(&mut w, k as u64, p, v, 0.0, r);
    }
    w
}

#[test]
fn elastic_periodic_gas_conserves_energy_and_momentum() {
    let mut w = gas(300, 0.35, 0.0, 1.0, 0.3, 7);
    w.prepare().unwrap();
    let e0 = w.kinetic_energy() + w.elastic_energy();
    let p0 = w.momentum();
    let mut worst: f64 = 0.0;
    let steps = 20_000;
    for s in 0..steps {
        w.step().unwrap();
        if s % 100 == 0 {
            let e = w.kinetic_energy() + w.elastic_energy();
            worst = worst.max(rel(e, e0));
        }
    }
    assert!(
        w.rebuilds() > 3,
        "particles crossed the cell: {}",
        w.rebuilds()
    );
    let crossed = w
        .particles()
        .iter()
        .all(|p| p.position[0] >= 0.0 && p.position[0] < w.cell_lengths().unwrap()[0]);
    assert!(crossed, "reported positions lie in the cell");
    assert!(worst < 2e-3, "energy drift {worst}");
    let p = w.momentum();
    assert!(
        (p - p0).norm() < 1e-10 * (1.0 + p0.norm()),
        "{p:?} vs {p0:?}"
    );
    let l = w.energy_ledger().unwrap();
    assert_eq!((l.work, l.friction), (0.0, 0.0));
    assert!(
        l.damping.abs() < 1e-12,
        "no dashpot at e = 1: {}",
        l.damping
    );
}

#[test]
fn affine_deformation_of_a_contact_free_cell_keeps_fluctuations_zero() {
    let mut w = periodic_world::<Dim2>([20.0, 20.0, 0.0], 0.5, 0.5, 1e-3);
    let mut id = 0;
    for i in 0..4 {
        for j in 0..4 {
            add(
                &mut w,
                id,
                [2.5 + 5.0 * i as f64, 1.3 + 5.0 * j as f64, 0.0],
                [0.0; 3],
                0.0,
                0.5,
            );
            id += 1;
        }
    }
    w.set_cell_control(CellControl::Rate([0.2, -0.15, 0.0]))
        .unwrap();
    let frac0: Vec<[f64; 2]> = w
        .particles()
        .iter()
        .map(|p| [p.position[0] / 20.0, p.position[1] / 20.0])
        .collect();
    w.prepare().unwrap();
    for _ in 0..1000 {
        w.step().unwrap();
    }
    let l = w.cell_lengths().unwrap();
    assert!(
        rel(l[0], 20.0 * (1.0 - 0.2e-3f64).powi(1000)) < 1e-12,
        "{l:?}"
    );
    assert!(rel(l[1], 20.0 * (1.0 + 0.15e-3f64).powi(1000)) < 1e-12);
    for (p, f) in w.particles().iter().zip(&frac0) {
        assert_eq!(p.velocity, [0.0; 3]);
        assert!((p.position[0] / l[0] - f[0]).abs() < 1e-12);
        assert!((p.position[1] / l[1] - f[1]).abs() < 1e-12);
    }
    assert_eq!(w.energy_ledger().unwrap().work, 0.0);
}

#[test]
fn compressed_hexagonal_lattice_has_the_analytic_stress() {
    let (nx, ny) = (8usize, 8usize);
    let a = 1.0;
    let delta = 0.01;
    let r = 0.5 * (a + delta);
    let h = a * 3f64.sqrt() / 2.0;
    let mut w = periodic_world::<Dim2>([nx as f64 * a, ny as f64 * h, 0.0], 0.5, 0.5, 1e-3);
    for j in 0..ny {
        for i in 0..nx {
            let x = (i as f64 + 0.5 * (j % 2) as f64 + 0.25) * a;
            let y = (j as f64 + 0.5) * h;
            add(&mut w, (j * nx + i) as u64, [x, y, 0.0], [0.0; 3], 0.0, r);
        }
    }
    w.prepare().unwrap();
    assert_eq!(w.touching_pairs(), 3 * nx * ny);
    let s = w.cell_stress().unwrap();
    let expected = 3f64.sqrt() * KN * delta / a;
    assert!(rel(s[0], expected) < 1e-12, "{} vs {expected}", s[0]);
    assert!(rel(s[1], expected) < 1e-12, "{} vs {expected}", s[1]);
    // the contact list gives the same (compression-positive) stress
    let (mut sxx, mut syy) = (0.0, 0.0);
    for c in w.contacts() {
        let f = [
            c.normal[0] * c.fn_mag + c.ft[0],
            c.normal[1] * c.fn_mag + c.ft[1],
        ];
        // branch from i to j, force on i: −branch ⊗ f
        sxx -= c.branch[0] * f[0];
        syy -= c.branch[1] * f[1];
    }
    let area = w.cell_volume().unwrap();
    assert!(rel(sxx / area, expected) < 1e-12 && rel(syy / area, expected) < 1e-12);
    // elastic energy: ½ kn δ² per contact
    assert!(
        rel(
            w.elastic_energy(),
            0.5 * KN * delta * delta * (3 * nx * ny) as f64
        ) < 1e-12
    );
}

/// Isotropic compaction of a gas to p₀ (every axis on its own stress), then
/// relaxation; returns the world at rest at p₀.
fn compacted(n: usize, mu: f64, seed: u64) -> World<Dim2> {
    let mut w = gas(n, 0.3, mu, 0.5, 0.0, seed);
    let rate = 2e-3 * (P0 / std::f64::consts::PI).sqrt();
    w.set_cell_control(CellControl::Isotropic {
        p0: P0,
        max_rate: rate,
        response: 0.05,
    })
    .unwrap();
    w.prepare().unwrap();
    let mut s = 0;
    loop {
        w.step().unwrap();
        s += 1;
        if s % 500 == 0 {
            let st = w.cell_stress().unwrap();
            let ke = w.kinetic_energy() / (n as f64 * P0);
            if (st[0] - P0).abs() < 1e-2 * P0 && (st[1] - P0).abs() < 1e-2 * P0 && ke < 1e-5 {
                return w;
            }
            assert!(s < 600_000, "no equilibrium at p0: {st:?}, ke {ke}");
        }
    }
}

struct Biaxial {
    p_error: f64,
    closure: f64,
    dissipated: f64,
    work: f64,
}

/// Strain-controlled compression along x at I = 10⁻³ under constant p, to ε₁.
fn biaxial(mut w: World<Dim2>, eps1: f64) -> Biaxial {
    let rate = 1e-3 * (P0 / std::f64::consts::PI).sqrt();
    w.set_cell_control(CellControl::ConstantMean {
        axis: 0,
        rate,
        p0: P0,
        // the Kruyt study's CHOICE (0.02 holds p too, 0.1 leaves 1–2 %)
        response: 0.05,
        integral: 100.0,
    })
    .unwrap();
    let l0 = w.cell_lengths().unwrap();
    let u0 = w.elastic_energy();
    let k0 = w.kinetic_energy();
    let led0 = w.energy_ledger().unwrap();
    let mut p_error: f64 = 0.0;
    let (mut sum, mut count, mut window) = (0.0, 0.0, 0u64);
    loop {
        w.step().unwrap();
        let l = w.cell_lengths().unwrap();
        let e1 = -(l[0] / l0[0]).ln();
        let s = w.cell_stress().unwrap();
        // mean p over windows of Δε₁ = 10⁻³ (the study's output interval)
        // after the first 2·10⁻³; the instantaneous p of 400 disks also
        // fluctuates with every rearrangement (±3 % seen)
        if e1 > 0.002 {
            let win = (e1 * 1e3) as u64;
            if win != window && count > 0.0 {
                p_error = p_error.max((sum / count - P0).abs() / P0);
                (sum, count) = (0.0, 0.0);
            }
            window = win;
            sum += 0.5 * (s[0] + s[1]);
            count += 1.0;
        }
        if e1 >= eps1 {
            break;
        }
    }
    let led = w.energy_ledger().unwrap();
    let work = led.work - led0.work;
    let dissipated = (led.friction - led0.friction) + (led.damping - led0.damping);
    let balance = work - (w.elastic_energy() - u0) - (w.kinetic_energy() - k0);
    Biaxial {
        p_error,
        closure: (balance - dissipated).abs() / dissipated,
        dissipated,
        work,
    }
}

#[test]
fn servo_holds_p0_and_the_energy_ledger_closes() {
    let w = compacted(400, 0.5, 11);
    let b = biaxial(w, 0.02);
    assert!(b.p_error < 0.01, "servo: max |⟨p⟩ − p0|/p0 = {}", b.p_error);
    assert!(b.work > 0.0 && b.dissipated > 0.0);
    assert!(
        b.closure < 0.01,
        "energy closure {} (W {}, D {})",
        b.closure,
        b.work,
        b.dissipated
    );
}

#[test]
fn periodic_runs_are_bitwise_equal_for_1_and_2_threads_and_across_a_checkpoint() {
    let pool = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
    };
    let run = |t: usize| {
        pool(t).install(|| {
            let mut w = compacted(1500, 0.3, 5);
            let h = w.state_bytes();
            // a checkpoint mid-way, restored into a fresh world
            for _ in 0..500 {
                w.step().unwrap();
            }
            let bytes = w.save_state();
            let mut fresh = gas(1500, 0.3, 0.3, 0.5, 0.0, 5);
            fresh.restore_state(&bytes).unwrap();
            for _ in 0..500 {
                w.step().unwrap();
                fresh.step().unwrap();
            }
            assert_eq!(
                w.state_bytes(),
                fresh.state_bytes(),
                "checkpoint, {t} threads"
            );
            assert_eq!(w.energy_ledger(), fresh.energy_ledger());
            (h, w.state_bytes(), w.energy_ledger().unwrap())
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a.0 == b.0 && a.1 == b.1, "thread count changed the state");
    assert_eq!(a.2, b.2);
}

#[test]
fn what_the_cell_cannot_do_is_a_clear_error() {
    // a wall in a periodic cell
    let mut w = periodic_world::<Dim2>([10.0, 10.0, 0.0], 0.5, 0.5, 1e-3);
    add(&mut w, 0, [5.0, 5.0, 0.0], [0.0; 3], 0.0, 0.5);
    w.add_wall(
        Box::new(Plane::new(
            Dim2::vec_from3([0.0, 0.0, 0.0]),
            Dim2::vec_from3([0.0, 1.0, 0.0]),
        )),
        0,
    );
    let e = w.prepare().unwrap_err().to_string();
    assert!(e.contains("periodic cell has no walls"), "{e}");
    // a cell shorter than twice the cutoff
    let mut w = periodic_world::<Dim2>([2.0, 10.0, 0.0], 0.5, 0.5, 1e-3);
    add(&mut w, 0, [1.0, 5.0, 0.0], [0.0; 3], 0.0, 0.5);
    let e = w.prepare().unwrap_err().to_string();
    assert!(
        e.contains("side 1") && e.contains("twice the neighbour cutoff"),
        "{e}"
    );
    // negative target pressure, unknown axis, a rate that inverts the cell
    let mut w = periodic_world::<Dim2>([10.0, 10.0, 0.0], 0.5, 0.5, 1e-3);
    let bad = [
        CellControl::Isotropic {
            p0: -1.0,
            max_rate: 1.0,
            response: 1.0,
        },
        CellControl::ConstantMean {
            axis: 2,
            rate: 1.0,
            p0: 1.0,
            response: 1.0,
            integral: 0.0,
        },
        CellControl::Rate([1e3, 0.0, 0.0]),
    ];
    let msgs: Vec<String> = bad
        .iter()
        .map(|c| match w.set_cell_control(*c) {
            Err(DemError::Setup(m)) => m,
            other => panic!("{c:?}: {other:?}"),
        })
        .collect();
    assert!(
        msgs[0].contains("target pressure must be positive"),
        "{}",
        msgs[0]
    );
    assert!(msgs[1].contains("not an axis of a 2D cell"), "{}", msgs[1]);
    assert!(msgs[2].contains("would shrink the cell"), "{}", msgs[2]);
    // an open world has no cell to control
    let mut open = World::<Dim2>::new(WorldConfig::default(), table(0.5, 0.5), vec![mat()]);
    assert!(open.set_cell_control(CellControl::Rate([0.0; 3])).is_err());
    assert!(open.cell_stress().is_none() && open.energy_ledger().is_none());
}

/// The periodic pair pass (Kruyt's cell) in its AVX2 and baseline builds
/// (`dem::isa`): the same bits and the same energy ledger. The only test of
/// this binary that sets the choice.
#[test]
fn avx2_and_baseline_builds_give_the_same_bits_periodic() {
    let run = || {
        // a dense gas squeezed by the cell's isotropic control: collisions,
        // friction and the cell's affine motion, without waiting for the
        // compaction to settle
        let mut w = gas(600, 0.6, 0.3, 0.5, 0.3, 5);
        w.set_cell_control(CellControl::Isotropic {
            p0: P0,
            max_rate: 2e-3 * (P0 / std::f64::consts::PI).sqrt(),
            response: 0.05,
        })
        .unwrap();
        let mut touching = 0;
        for _ in 0..4000 {
            w.step().unwrap();
            touching += w.touching_pairs();
        }
        assert!(touching > 10_000, "the gas must collide ({touching})");
        (w.state_bytes(), w.energy_ledger().unwrap())
    };
    match dem::isa::with_each_build(run) {
        Some((fast, base)) => {
            assert!(fast.0 == base.0, "the AVX2 build changed the state");
            assert_eq!(fast.1, base.1);
        }
        None => eprintln!("not testable here: this CPU has no AVX2"),
    }
}
