//! Rounded-cap rectangles (rcr) and controlled walls, against analytic
//! results (issue #13): resting and tipping on a wall, the two-point
//! side–side contact's force and torque, conservation in an elastic gas,
//! bitwise determinism across threads and a checkpoint, and a static
//! packing whose contact stress equals the servo walls' stress.

use dem::contact::{ContactOptions, Material, PairParams, PairTable, TangentialDamping};
use dem::math::{Dim, Dim2};
use dem::wall::{ControlledPlane, Plane, WallControl};
use dem::world::{MassModel, ParticleInit, World, WorldConfig};
use dem::{Rot2, Shape};
use nalgebra::Vector2;
use std::f64::consts::PI;

const KN: f64 = 1e5;

fn v2(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

fn material() -> Material {
    Material {
        density: 1000.0,
        youngs_modulus: f64::INFINITY,
        poisson_ratio: 0.0,
    }
}

/// Species 0: particles, species 1: walls; `e` restitution, `mu` friction
/// (particle–particle and particle–wall).
fn world(dt: f64, g: f64, e: f64, mu: f64) -> World<Dim2> {
    let mut table = PairTable::new(2);
    let p = PairParams::linear(KN, 0.5 * KN, e, mu, TangentialDamping::EqualNormal);
    for (a, b) in [(0, 0), (0, 1), (1, 1)] {
        table.set(a, b, p);
    }
    let cfg = WorldConfig::<Dim2> {
        dt,
        gravity: v2(0.0, -g),
        contact: ContactOptions::default(),
        mass_model: MassModel::Disk { thickness: 1.0 },
        ..Default::default()
    };
    World::new(cfg, table, vec![material(), material()])
}

fn init(id: u64, x: Vector2<f64>, v: Vector2<f64>, w: f64) -> ParticleInit<Dim2> {
    ParticleInit {
        id,
        position: x,
        velocity: v,
        omega: w,
        radius: 0.01,
        species: 0,
        tag: 0,
    }
}

const RCR: Shape = Shape::Rcr {
    length: 0.014,
    cap_radius: 0.003,
};

fn rcr_mass() -> f64 {
    1000.0 * Shape::rcr_area(0.014, 0.003)
}

#[test]
fn an_rcr_on_a_flat_wall_rests_on_two_contacts_without_torque() {
    let m = rcr_mass();
    let dt = 0.02 * (m / KN).sqrt();
    let mut w = world(dt, 9.81, 0.3, 0.5);
    w.add_wall(Box::new(Plane::new(v2(0.0, 0.0), v2(0.0, 1.0))), 1);
    // lying almost flat, just above the wall
    w.add_shaped_particle(
        init(1, v2(0.0, 0.0035), v2(0.0, 0.0), 0.0),
        RCR,
        Rot2::from_angle(0.01),
    )
    .unwrap();
    for _ in 0..200_000 {
        w.step().unwrap();
    }
    let p = w.particles()[0];
    let c = w.contacts();
    assert_eq!(c.len(), 2, "{c:?}");
    assert!(c.iter().all(|c| c.wall == Some(0) && c.elongated == 1));
    assert!(c[1].second && !c[0].second);
    // each end carries half the weight, the torque vanishes
    let weight = m * 9.81;
    for k in &c {
        assert!(
            (k.fn_mag / (0.5 * weight) - 1.0).abs() < 1e-6,
            "{}",
            k.fn_mag
        );
    }
    let (f, t) = w.loads()[0];
    assert!((f[1] / weight - 1.0).abs() < 1e-9 && f[0].abs() < 1e-9 * weight);
    assert!(t[2].abs() < 1e-9 * weight * 0.007, "torque {}", t[2]);
    assert!(p.angle.abs() < 1e-6, "angle {}", p.angle);
    // resting at the overlap of the two springs in series with the weight
    let delta = 0.5 * weight / KN;
    assert!((p.position[1] - (0.003 - delta)).abs() < 1e-9);
}

#[test]
fn an_rcr_standing_on_its_cap_tips_over_towards_its_lean() {
    let m = rcr_mass();
    let dt = 0.02 * (m / KN).sqrt();
    let mut w = world(dt, 9.81, 0.3, 0.8);
    w.add_wall(Box::new(Plane::new(v2(0.0, 0.0), v2(0.0, 1.0))), 1);
    // the axis 0.1 rad from vertical, leaning towards +x, on its lower cap
    let theta = 0.5 * PI - 0.1;
    let axis = Dim2::body_axis(Rot2::from_angle(theta));
    let centre = v2(0.0, 0.003) + axis * 0.007;
    w.add_shaped_particle(
        init(1, centre, v2(0.0, 0.0), 0.0),
        RCR,
        Rot2::from_angle(theta),
    )
    .unwrap();
    let mut early = None;
    for s in 0..400_000 {
        w.step().unwrap();
        if s == 2000 {
            early = Some(w.particles()[0]);
        }
    }
    let early = early.unwrap();
    // it starts turning clockwise (the angle falls)
    assert!(early.omega[2] < 0.0 && early.angle < theta);
    let p = w.particles()[0];
    // lying down along +x: angle ≈ 0 (mod π), the centre moved to +x
    let a = p.angle.rem_euclid(PI);
    assert!(a.min(PI - a) < 1e-3, "angle {}", p.angle);
    assert!(p.position[0] > centre.x + 0.003, "x {}", p.position[0]);
    assert!(p.position[1] < 0.0031);
}

#[test]
fn side_side_contact_gives_the_analytic_forces_and_torques() {
    let mut w = world(1e-6, 0.0, 1.0, 0.5);
    let (h, cap, delta, s) = (0.007, 0.003, 1e-4, 0.004);
    w.add_shaped_particle(
        init(1, v2(0.0, 0.0), v2(0.0, 0.0), 0.0),
        RCR,
        Rot2::default(),
    )
    .unwrap();
    w.add_shaped_particle(
        init(2, v2(s, -(2.0 * cap - delta)), v2(0.0, 0.0), 0.0),
        RCR,
        Rot2::default(),
    )
    .unwrap();
    w.prepare().unwrap();
    let c = w.contacts();
    assert_eq!(c.len(), 2, "{c:?}");
    assert!(c.iter().all(|c| c.elongated == 2));
    assert!(!c[0].second && c[1].second);
    // the ends of the common interval [s − h, h] on i's side
    assert!((c[0].point[0] - (s - h)).abs() < 1e-15);
    assert!((c[1].point[0] - h).abs() < 1e-15);
    for k in &c {
        assert!((k.fn_mag - KN * delta).abs() < 1e-9 * KN * delta);
        assert!((k.point[1] + (cap - 0.5 * delta)).abs() < 1e-15);
    }
    let l = w.loads();
    let f = KN * delta;
    assert!((l[0].0[1] - 2.0 * f).abs() < 1e-9 * f && l[0].0[0].abs() < 1e-12 * f);
    assert!((l[1].0[1] + 2.0 * f).abs() < 1e-9 * f);
    // torques about the centres: f (s − h) + f h = f s on both
    assert!((l[0].1[2] - f * s).abs() < 1e-9 * f * s, "{}", l[0].1[2]);
    assert!((l[1].1[2] - f * s).abs() < 1e-9 * f * s, "{}", l[1].1[2]);
}

/// 60 rcr and 60 disks on a lattice with random velocities and spins.
fn gas(w: &mut World<Dim2>, seed: u64) {
    let mut rng = dem::rng::Rng::new(seed);
    let mut id = 0;
    for a in 0..11 {
        for b in 0..11 {
            id += 1;
            let x = v2(0.025 * a as f64, 0.025 * b as f64);
            let v = v2(rng.uniform() - 0.5, rng.uniform() - 0.5) * 0.4;
            let spin = 40.0 * (rng.uniform() - 0.5);
            if id % 2 == 0 {
                w.add_shaped_particle(
                    init(id, x, v, spin),
                    RCR,
                    Rot2::from_angle(PI * rng.uniform()),
                )
                .unwrap();
            } else {
                w.add_particle(ParticleInit {
                    radius: 0.006,
                    ..init(id, x, v, spin)
                });
            }
        }
    }
}

fn energy(w: &World<Dim2>) -> f64 {
    w.kinetic_energy() + w.elastic_energy()
}

#[test]
fn an_elastic_rcr_gas_conserves_energy_and_angular_momentum() {
    let m = rcr_mass();
    // frictionless and undamped: the energy is conserved
    let mut w = world(0.01 * (m / KN).sqrt(), 0.0, 1.0, 0.0);
    gas(&mut w, 7);
    w.prepare().unwrap();
    let (e0, l0) = (energy(&w), w.angular_momentum());
    let mut contacts = 0;
    for _ in 0..40_000 {
        w.step().unwrap();
        contacts += w.touching_pairs();
    }
    assert!(contacts > 1000, "the gas must collide ({contacts})");
    let (e1, l1) = (energy(&w), w.angular_momentum());
    assert!((e1 / e0 - 1.0).abs() < 1e-3, "energy {e0} → {e1}");
    assert!(
        (l1 - l0).abs() < 1e-9 * l0.abs().max(1e-12),
        "L {l0} → {l1}"
    );
    // with friction (undamped springs) the angular momentum still holds:
    // each contact's forces act at one point on both bodies
    let mut w = world(0.01 * (m / KN).sqrt(), 0.0, 1.0, 0.5);
    gas(&mut w, 8);
    w.prepare().unwrap();
    let l0 = w.angular_momentum();
    for _ in 0..40_000 {
        w.step().unwrap();
    }
    let l1 = w.angular_momentum();
    assert!((l1 - l0).abs() < 1e-9 * l0.abs(), "L {l0} → {l1}");
}

#[test]
fn shaped_runs_are_bitwise_identical_for_any_thread_count_and_across_a_checkpoint() {
    let m = rcr_mass();
    let run = |threads: usize, split: Option<u64>| -> Vec<u8> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mk = || {
                let mut w = world(0.02 * (m / KN).sqrt(), 9.81, 0.5, 0.5);
                w.add_wall(Box::new(Plane::new(v2(0.0, -0.01), v2(0.0, 1.0))), 1);
                gas(&mut w, 3);
                w
            };
            let mut w = mk();
            let total = 6000;
            let first = split.unwrap_or(total);
            for _ in 0..first {
                w.step().unwrap();
            }
            if split.is_some() {
                let bytes = w.save_state();
                let mut w2 = mk();
                w2.restore_state(&bytes).unwrap();
                w = w2;
                for _ in first..total {
                    w.step().unwrap();
                }
            }
            w.state_bytes()
        })
    };
    let one = run(1, None);
    assert_eq!(one, run(2, None));
    assert_eq!(one, run(4, None));
    assert_eq!(one, run(2, Some(2500)));
}

#[test]
fn a_static_mixed_packing_carries_the_servo_walls_stress() {
    // disks and rcr in a box: left and bottom walls fixed, right and top
    // walls at the stress σ₀, all walls frictionless; once static the contact stress (1/V) Σ f ⊗ ℓ
    // equals the walls' within 1 %
    let m = rcr_mass();
    let sigma = 50.0; // N/m
    let mut w = world(0.05 * (m / KN).sqrt(), 0.0, 0.1, 0.3);
    // frictionless walls (spec C.2): with wall friction the walls' shear
    // forces add their moments to the boundary stress
    w.table.set(
        0,
        1,
        PairParams::linear(KN, 0.5 * KN, 0.1, 0.0, TangentialDamping::EqualNormal),
    );
    let (lx, ly) = (0.2, 0.2);
    let servo = WallControl::Stress {
        stress: sigma,
        response: 2e-3,
        integral: 0.0,
        retreat: 0.0,
        max_speed: 0.05,
        max_contact_force: f64::INFINITY,
    };
    w.add_wall(Box::new(Plane::new(v2(0.0, 0.0), v2(1.0, 0.0))), 1);
    w.add_wall(Box::new(Plane::new(v2(0.0, 0.0), v2(0.0, 1.0))), 1);
    w.add_wall(
        Box::new(ControlledPlane::new(v2(lx, 0.0), v2(-1.0, 0.0), servo).unwrap()),
        1,
    );
    w.add_wall(
        Box::new(ControlledPlane::new(v2(0.0, ly), v2(0.0, -1.0), servo).unwrap()),
        1,
    );
    let mut rng = dem::rng::Rng::new(11);
    let mut id = 0;
    for a in 0..10 {
        for b in 0..10 {
            id += 1;
            let x = v2(0.01 + 0.02 * a as f64, 0.01 + 0.02 * b as f64);
            if rng.uniform() < 0.5 {
                w.add_shaped_particle(
                    init(id, x, v2(0.0, 0.0), 0.0),
                    RCR,
                    Rot2::from_angle(PI * rng.uniform()),
                )
                .unwrap();
            } else {
                w.add_particle(ParticleInit {
                    radius: 0.006 + 0.003 * rng.uniform(),
                    ..init(id, x, v2(0.0, 0.0), 0.0)
                });
            }
        }
    }
    for _ in 0..300_000 {
        w.step().unwrap();
    }
    // static: the translational E_kin below 10⁻⁶ N σ₀ d² (d = 2 cm; the
    // servos keep a residual jitter of that size), and no particle that
    // carries a contact moving or turning its tip faster than an rcr
    // holding all of that energy would. A rattler without contacts may
    // keep spinning for ever (nothing damps a free spin) and carries no
    // stress: it is not counted.
    let still = 1e-6 * 100.0 * sigma * 0.02 * 0.02;
    assert!(
        w.translational_energy() < still,
        "not static: {}",
        w.translational_energy()
    );
    let v_still = (2.0 * still / m).sqrt();
    let counts = w.contact_counts();
    for (p, &c) in w.particles().iter().zip(&counts) {
        let tip = p.omega[2].abs() * p.radius;
        assert!(
            c == 0 || tip.max(p.velocity[0].hypot(p.velocity[1])) < v_still,
            "particle {} with {c} contacts moves: tip {tip:e} m/s",
            p.id
        );
    }
    let (right, top) = (
        w.walls()[2].plane().unwrap().0,
        w.walls()[3].plane().unwrap().0,
    );
    let (bx, by) = (right.x, top.y);
    let area = bx * by;
    let (mut sxx, mut syy) = (0.0, 0.0);
    for c in w.contacts().iter().filter(|c| c.j.is_some()) {
        let f = [
            c.normal[0] * c.fn_mag + c.ft[0],
            c.normal[1] * c.fn_mag + c.ft[1],
        ];
        // force on i along the branch i → j: compression positive
        sxx -= f[0] * c.branch[0] / area;
        syy -= f[1] * c.branch[1] / area;
    }
    // plus the wall contacts: the wall's force at the contact point, its
    // branch from the centre to the point (counted once)
    for c in w.contacts().iter().filter(|c| c.j.is_none()) {
        let f = [
            c.normal[0] * c.fn_mag + c.ft[0],
            c.normal[1] * c.fn_mag + c.ft[1],
        ];
        sxx -= f[0] * 0.5 * c.branch[0] / area;
        syy -= f[1] * 0.5 * c.branch[1] / area;
    }
    let wall_x = -w.wall_load(2).force.x / by;
    let wall_y = -w.wall_load(3).force.y / bx;
    for (contact, wall) in [(sxx, wall_x), (syy, wall_y)] {
        assert!(
            (wall / sigma - 1.0).abs() < 0.01,
            "wall {wall} vs σ₀ {sigma}"
        );
        assert!(
            (contact / wall - 1.0).abs() < 0.01,
            "contact {contact} vs wall {wall}"
        );
    }
}

#[test]
fn the_shape_aware_list_keeps_every_touching_pair_of_spinning_rcr() {
    // a dense gas spinning fast: the tips sweep the skin in tens of
    // steps while the centres take hundreds, so a list that counted only
    // the centres' moves would miss pairs. Every pair that overlaps by
    // brute force over all pairs must be a contact of the pair pass.
    let m = rcr_mass();
    let mut w = world(0.01 * (m / KN).sqrt(), 0.0, 1.0, 0.0);
    let mut rng = dem::rng::Rng::new(3);
    let mut id = 0;
    for a in 0..12 {
        for b in 0..12 {
            id += 1;
            let x = v2(0.0205 * a as f64, 0.0205 * b as f64);
            let v = v2(rng.uniform() - 0.5, rng.uniform() - 0.5) * 0.04;
            let spin = 100.0 * (rng.uniform() - 0.5);
            w.add_shaped_particle(
                init(id, x, v, spin),
                RCR,
                Rot2::from_angle(PI * rng.uniform()),
            )
            .unwrap();
        }
    }
    w.prepare().unwrap();
    let (mut checked, mut touching) = (0, 0);
    for step in 0..8000 {
        w.step().unwrap();
        if step % 2 != 0 {
            continue;
        }
        let ps = w.particles();
        let body = |p: &dem::world::ParticleState| dem::shape::Body {
            center: v2(p.position[0], p.position[1]),
            axis: v2(p.angle.cos(), p.angle.sin()),
            half: p.shape.half_length(),
            cap: p.shape.cap_radius(p.radius),
        };
        let contacts: std::collections::BTreeSet<(u64, u64)> = w
            .contacts()
            .iter()
            .filter_map(|c| c.j.map(|j| (c.i.min(j), c.i.max(j))))
            .collect();
        for a in 0..ps.len() {
            for b in a + 1..ps.len() {
                let cps = dem::shape::segment_contacts::<Dim2>(&body(&ps[a]), &body(&ps[b]), true);
                let deepest = cps
                    .points
                    .iter()
                    .flatten()
                    .map(|c| c.delta)
                    .fold(0.0, f64::max);
                if deepest > 1e-6 * 0.003 {
                    touching += 1;
                    assert!(
                        contacts.contains(&(ps[a].id.min(ps[b].id), ps[a].id.max(ps[b].id))),
                        "step {step}: particles {} and {} overlap by {deepest:e} m, not in contact",
                        ps[a].id,
                        ps[b].id
                    );
                }
            }
        }
        checked += 1;
    }
    assert!(
        checked == 4000 && touching > 1000,
        "{checked} checks, {touching} touching pairs seen"
    );
    // the criterion was exercised: the list was rebuilt many times
    assert!(w.rebuilds() >= 10, "{} rebuilds", w.rebuilds());
}

/// The shaped narrow phase in its AVX2 and baseline builds (`dem::isa`):
/// the same bits. The only test of this binary that sets the choice.
#[test]
fn avx2_and_baseline_builds_give_the_same_bits_for_rcr() {
    let m = rcr_mass();
    let run = || {
        let mut w = world(0.02 * (m / KN).sqrt(), 9.81, 0.5, 0.5);
        w.add_wall(Box::new(Plane::new(v2(0.0, -0.01), v2(0.0, 1.0))), 1);
        gas(&mut w, 3);
        for _ in 0..6000 {
            w.step().unwrap();
        }
        assert!(w.touching_pairs() > 0);
        w.state_bytes()
    };
    match dem::isa::with_each_build(run) {
        Some((fast, base)) => assert!(fast == base, "the AVX2 build changed the state"),
        None => eprintln!("not testable here: this CPU has no AVX2"),
    }
}

/// The shaped pairs four at a time (`world::shaped`, the pair pass's
/// default) and one at a time (`World::shaped_kernel`): the same bits, for
/// the linear law with projected springs and for Hertz with turned springs
/// and the normal force clipped at zero; a settling mixed heap with
/// friction, so that pairs stick, slide, open, and touch side by side.
#[test]
fn lanes_and_scalar_shaped_kernels_give_the_same_bits() {
    let m = rcr_mass();
    let hertz = |w: &mut World<Dim2>| {
        let mat = Material {
            density: 1000.0,
            youngs_modulus: 1e9,
            poisson_ratio: 0.3,
        };
        let mut table = PairTable::new(2);
        for (a, b) in [(0, 0), (0, 1), (1, 1)] {
            table.set(a, b, PairParams::hertz(&mat, &mat, 0.5, 0.5));
        }
        let cfg = WorldConfig::<Dim2> {
            contact: ContactOptions {
                law: dem::LawKind::HertzMindlin,
                limit_force: true,
                spring_rotation: dem::contact::SpringRotation::Rotate,
            },
            ..w.cfg.clone()
        };
        *w = World::new(cfg, table, vec![mat, mat]);
    };
    for law in ["linear", "hertz"] {
        let run = |scalar: bool| {
            dem::world::force_scalar_shaped(scalar);
            let mut w = world(0.02 * (m / KN).sqrt(), 9.81, 0.5, 0.5);
            if law == "hertz" {
                hertz(&mut w);
            }
            w.add_wall(Box::new(Plane::new(v2(0.0, -0.01), v2(0.0, 1.0))), 1);
            gas(&mut w, 3);
            let (mut two_point, mut sliding) = (0, 0);
            for step in 0..8000 {
                w.step().unwrap();
                if step % 200 == 0 {
                    let c = w.contacts();
                    two_point += c.iter().filter(|c| c.second).count();
                    sliding += c.iter().filter(|c| c.sliding).count();
                }
            }
            dem::world::force_scalar_shaped(false);
            (
                w.state_bytes(),
                format!("{:?}", w.contacts()),
                two_point,
                sliding,
            )
        };
        let (lanes, scalar) = (run(false), run(true));
        eprintln!(
            "{law}: {} two-point and {} sliding contacts seen",
            lanes.2, lanes.3
        );
        assert!(
            lanes.2 > 0 && lanes.3 > 0,
            "{law}: {} two-point, {} sliding",
            lanes.2,
            lanes.3
        );
        assert!(lanes.0 == scalar.0, "{law}: the lanes changed the state");
        assert_eq!(lanes.1, scalar.1, "{law}: the lanes changed the contacts");
    }
}

/// The springs of rcr contacts, a side–side contact's second spring
/// included, are carried across list rebuilds whether the rebuild
/// re-sorts the particles or not (`WorldConfig::resort_every`). A
/// frictional pile of rcr settling on a floor runs once with one list for
/// the whole run (a huge skin, never re-sorted) and twice with a tiny
/// skin, its list rebuilt at nearly every step: never re-sorted, it keeps
/// the particle order and so the summation order of the one-list run, and
/// must give its bits; re-sorted at every 4th rebuild, only the round-off
/// of another order may remain.
#[test]
fn rcr_springs_survive_rebuilds_with_and_without_a_re_sort() {
    let m = rcr_mass();
    let run = |skin: f64, resort: u32| {
        let mut w = world(0.05 * (m / KN).sqrt(), 9.81, 0.3, 0.5);
        w.cfg.skin = Some(skin);
        w.cfg.resort_every = resort;
        w.add_wall(Box::new(Plane::new(v2(0.0, 0.0), v2(0.0, 1.0))), 1);
        let mut rng = dem::rng::Rng::new(5);
        for k in 0..48u64 {
            let x = v2(0.021 * (k % 8) as f64, 0.01 + 0.008 * (k / 8) as f64);
            let angle = 0.2 * (rng.uniform() - 0.5);
            w.add_shaped_particle(
                init(k + 1, x, v2(0.0, 0.0), 0.0),
                RCR,
                Rot2::from_angle(angle),
            )
            .unwrap();
        }
        let mut two_point = 0;
        for s in 0..6000 {
            w.step().unwrap();
            w.set_record_contacts(s % 200 == 198);
            if s % 200 == 199 {
                two_point += w.contacts().iter().filter(|c| c.second).count();
            }
        }
        (w.particles(), w.rebuilds(), two_point)
    };
    let (a, ra, two_point) = run(0.3, 0);
    let (b, rb, _) = run(1e-5, 0);
    let (c, rc, _) = run(1e-5, 4);
    assert_eq!(ra, 1);
    assert!(rb > 1000 && rc > 1000, "rebuilds {rb}, {rc}");
    assert!(two_point > 100, "{two_point} side–side contacts seen");
    let bits = |ps: &[dem::world::ParticleState]| {
        ps.iter()
            .flat_map(|p| {
                [
                    p.position[0],
                    p.position[1],
                    p.velocity[0],
                    p.velocity[1],
                    p.angle,
                ]
            })
            .map(f64::to_bits)
            .collect::<Vec<_>>()
    };
    assert!(
        bits(&a) == bits(&b),
        "never re-sorted: not the one-list run's bits"
    );
    let scale = a
        .iter()
        .map(|p| v2(p.velocity[0], p.velocity[1]).norm())
        .fold(0.0, f64::max);
    let dv = a
        .iter()
        .zip(&c)
        .map(|(p, q)| v2(p.velocity[0] - q.velocity[0], p.velocity[1] - q.velocity[1]).norm())
        .fold(0.0, f64::max);
    assert!(
        dv / scale < 1e-6,
        "re-sorted: velocity mismatch {}",
        dv / scale
    );
}
