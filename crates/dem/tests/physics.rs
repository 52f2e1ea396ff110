//! Verification of the engine against analytic results (spec §1, Chung & Ooi
//! 2011 tests 1, 2 and 4, research/dem-anchors.md §3). Every tolerance here is
//! the one the issue states; none was widened to pass.

use dem::contact::{ContactOptions, LawKind, Material, PairParams, PairTable, TangentialDamping};
use dem::math::{Dim, Dim2, Dim3, Vector};
use dem::wall::{Cylinder, Plane};
use dem::world::{MassModel, ParticleInit, World, WorldConfig};
use nalgebra::{Vector2, Vector3};
use std::f64::consts::PI;

fn v3(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

fn particle<D: Dim>(id: u64, x: D::V, v: D::V, r: f64, species: u32) -> ParticleInit<D> {
    ParticleInit {
        id,
        position: x,
        velocity: v,
        omega: D::A::zero(),
        radius: r,
        species,
        tag: 0,
    }
}

fn rigid() -> Material {
    Material {
        density: 1.0,
        youngs_modulus: f64::INFINITY,
        poisson_ratio: 0.0,
    }
}

/// Hertz analytic head-on impact (dem-anchors §3.1).
struct HertzImpact {
    dmax: f64,
    fmax: f64,
    tc: f64,
}
fn hertz_theory(mstar: f64, rstar: f64, estar: f64, v: f64) -> HertzImpact {
    let dmax = (15.0 * mstar * v * v / (16.0 * estar * rstar.sqrt())).powf(0.4);
    let fmax = 4.0 / 3.0 * estar * rstar.sqrt() * dmax.powf(1.5);
    HertzImpact {
        dmax,
        fmax,
        tc: 2.9432 * dmax / v,
    }
}

/// Measured (max overlap, max force, duration) within 1 % of Hertz theory,
/// and the theory itself equal to the reference's tabulated values.
fn assert_hertz_impact(measured: (f64, f64, f64), th: &HertzImpact, tabulated: (f64, f64, f64)) {
    let (dmax, fmax, tc) = measured;
    assert!(
        (th.dmax / tabulated.0 - 1.0).abs() < 2e-3
            && (th.fmax / tabulated.1 - 1.0).abs() < 2e-3
            && (th.tc / tabulated.2 - 1.0).abs() < 2e-3,
        "theory {:?} vs table {tabulated:?}",
        (th.dmax, th.fmax, th.tc)
    );
    assert!(
        (dmax / th.dmax - 1.0).abs() < 0.01,
        "dmax {dmax} vs {}",
        th.dmax
    );
    assert!(
        (fmax / th.fmax - 1.0).abs() < 0.01,
        "fmax {fmax} vs {}",
        th.fmax
    );
    assert!((tc / th.tc - 1.0).abs() < 0.01, "tc {tc} vs {}", th.tc);
}

/// Step until the (single) contact has begun and ended.
fn through_one_contact<D: Dim>(w: &mut World<D>, max_steps: usize) {
    let mut touched = false;
    for _ in 0..max_steps {
        w.step().unwrap();
        let c = !w.contacts().is_empty();
        touched |= c;
        if touched && !c {
            return;
        }
    }
    panic!("contact did not begin and end within {max_steps} steps (touched: {touched})");
}

/// Track max overlap, max normal force and contact duration of a head-on impact.
fn measure_impact<D: Dim>(w: &mut World<D>, max_steps: usize) -> (f64, f64, f64) {
    let (mut dmax, mut fmax) = (0.0f64, 0.0f64);
    let (mut t_on, mut t_off) = (None, None);
    for _ in 0..max_steps {
        w.step().unwrap();
        let c = w.contacts();
        if let Some(c) = c.first() {
            if t_on.is_none() {
                t_on = Some(w.time());
            }
            dmax = dmax.max(c.overlap);
            fmax = fmax.max(c.fn_mag);
        } else if t_on.is_some() {
            t_off = Some(w.time());
            break;
        }
    }
    (dmax, fmax, t_off.unwrap() - t_on.unwrap())
}

#[test]
fn chung_ooi_1_hertz_sphere_sphere() {
    // glass: E = 48 GPa, ν = 0.2, ρ = 2800, R = 10 mm, ±10 m/s
    let glass = Material {
        density: 2800.0,
        youngs_modulus: 48e9,
        poisson_ratio: 0.2,
    };
    let mut table = PairTable::new(1);
    table.set(0, 0, PairParams::hertz(&glass, &glass, 1.0, 0.35));
    let dt = 2e-8;
    let cfg = WorldConfig::<Dim3> {
        dt,
        contact: ContactOptions {
            law: LawKind::HertzMindlin,
            limit_force: false,
            spring_rotation: Default::default(),
        },
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![glass]);
    let r = 0.01;
    w.add_particle(particle(
        0,
        v3(-r - 1e-6, 0.0, 0.0),
        v3(10.0, 0.0, 0.0),
        r,
        0,
    ));
    w.add_particle(particle(
        1,
        v3(r + 1e-6, 0.0, 0.0),
        v3(-10.0, 0.0, 0.0),
        r,
        0,
    ));
    let m = w.mass(0);
    let th = hertz_theory(m / 2.0, r / 2.0, 48e9 / (2.0 * (1.0 - 0.04)), 20.0);
    assert_hertz_impact(
        measure_impact(&mut w, 100_000),
        &th,
        (274.1e-6, 10.70e3, 40.3e-6),
    );
}

#[test]
fn chung_ooi_2_hertz_sphere_rigid_plane() {
    // Al alloy: E = 70 GPa, ν = 0.3, ρ = 2699, R = 0.1 m, v = 0.2 m/s onto a rigid plane
    let al = Material {
        density: 2699.0,
        youngs_modulus: 70e9,
        poisson_ratio: 0.3,
    };
    let mut table = PairTable::new(2);
    table.set(0, 0, PairParams::hertz(&al, &al, 1.0, 0.0));
    table.set(0, 1, PairParams::hertz(&al, &rigid(), 1.0, 0.0));
    let dt = 2e-7;
    let cfg = WorldConfig::<Dim3> {
        dt,
        contact: ContactOptions {
            law: LawKind::HertzMindlin,
            limit_force: false,
            spring_rotation: Default::default(),
        },
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![al, rigid()]);
    w.add_wall(
        Box::new(Plane::new(v3(0.0, 0.0, 0.0), v3(0.0, 0.0, 1.0))),
        1,
    );
    let r = 0.1;
    w.add_particle(particle(
        0,
        v3(0.0, 0.0, r + 1e-7),
        v3(0.0, 0.0, -0.2),
        r,
        0,
    ));
    let m = w.mass(0);
    let th = hertz_theory(m, r, 70e9 / (1.0 - 0.09), 0.2);
    assert_hertz_impact(
        measure_impact(&mut w, 100_000),
        &th,
        (49.7e-6, 11.37e3, 732e-6),
    );
}

/// Head-on binary collision; returns the measured restitution.
fn binary_restitution(law: LawKind, e: f64) -> f64 {
    let steel = Material {
        density: 7850.0,
        youngs_modulus: 2.1e11,
        poisson_ratio: 0.3,
    };
    let mut table = PairTable::new(1);
    let r = 0.005;
    let (p, dt) = match law {
        LawKind::Linear => (
            PairParams::linear(1e4, 2.9e3, e, 0.5, TangentialDamping::FromKt),
            2e-6,
        ),
        LawKind::HertzMindlin => (PairParams::hertz(&steel, &steel, e, 0.5), 5e-8),
    };
    table.set(0, 0, p);
    let cfg = WorldConfig::<Dim3> {
        dt,
        contact: ContactOptions {
            law,
            limit_force: false,
            spring_rotation: Default::default(),
        },
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![steel]);
    // linear law: slower impact (kn = 1e4 N/m is soft for 5 mm steel); its e does not depend on speed
    let v = if law == LawKind::Linear { 0.2 } else { 1.5 };
    w.add_particle(particle(0, v3(-r - 1e-5, 0.0, 0.0), v3(v, 0.0, 0.0), r, 0));
    w.add_particle(particle(1, v3(r + 1e-5, 0.0, 0.0), v3(-v, 0.0, 0.0), r, 0));
    through_one_contact(&mut w, 1_000_000);
    let ps = w.particles();
    (ps[1].velocity[0] - ps[0].velocity[0]) / (2.0 * v)
}

#[test]
fn restitution_linear_and_hertz() {
    for law in [LawKind::Linear, LawKind::HertzMindlin] {
        for e in [0.1, 0.5, 0.71, 0.9] {
            let got = binary_restitution(law, e);
            assert!(
                (got / e - 1.0).abs() < 0.01,
                "{law:?} e={e}: measured {got}"
            );
        }
    }
}

#[test]
fn chung_ooi_4_oblique_impact_gross_sliding() {
    // Al oxide sphere, R = 2.5 mm, |v| = 3.9 m/s, μ = 0.092, e = 0.98, rigid plane
    let ox = Material {
        density: 4000.0,
        youngs_modulus: 380e9,
        poisson_ratio: 0.23,
    };
    let (mu, e, vmag, r) = (0.092, 0.98, 3.9, 0.0025);
    for theta_deg in [40.0f64, 50.0, 60.0, 70.0, 80.0] {
        let th = theta_deg.to_radians();
        let mut table = PairTable::new(2);
        table.set(0, 0, PairParams::hertz(&ox, &ox, e, mu));
        table.set(0, 1, PairParams::hertz(&ox, &rigid(), e, mu));
        let cfg = WorldConfig::<Dim3> {
            dt: 2e-9,
            contact: ContactOptions {
                law: LawKind::HertzMindlin,
                limit_force: false,
                spring_rotation: Default::default(),
            },
            ..Default::default()
        };
        let mut w = World::new(cfg, table, vec![ox, rigid()]);
        w.add_wall(
            Box::new(Plane::new(v3(0.0, 0.0, 0.0), v3(0.0, 0.0, 1.0))),
            1,
        );
        let (vt, vn) = (vmag * th.sin(), vmag * th.cos());
        w.add_particle(particle(0, v3(0.0, 0.0, r + 1e-8), v3(vt, 0.0, -vn), r, 0));
        through_one_contact(&mut w, 200_000);
        let p = w.particles()[0];
        let et = p.velocity[0] / vt;
        // contact-point tangential velocity: v + ω × (−R ẑ), x component v_x − ω_y R
        let vcp = p.velocity[0] - p.omega[1] * r;
        let angle = (vcp / p.velocity[2]).atan().to_degrees();
        let et_ref = 1.0 - mu * (1.0 + e) / th.tan();
        let angle_ref = ((th.tan() - 3.5 * mu * (1.0 + e)) / e).atan().to_degrees();
        let w_ref = -2.5 * mu * (1.0 + e) * vmag * th.cos() / r;
        assert!(
            (et / et_ref - 1.0).abs() < 0.03,
            "θ={theta_deg}: e_t {et} vs {et_ref}"
        );
        assert!(
            (angle / angle_ref - 1.0).abs() < 0.03,
            "θ={theta_deg}: angle {angle} vs {angle_ref}"
        );
        // ω about y: a sphere sliding along +x on a plane below spins with ω_y > 0 in our frame;
        // the reference ω' is the magnitude with its sign convention (−)
        assert!(
            (p.omega[1].abs() / w_ref.abs() - 1.0).abs() < 0.03,
            "θ={theta_deg}: ω {} vs {w_ref}",
            p.omega[1]
        );
    }
}

fn settle_on_plane(law: LawKind) -> (f64, f64) {
    let glass = Material {
        density: 2500.0,
        youngs_modulus: 1e8,
        poisson_ratio: 0.25,
    };
    let mut table = PairTable::new(2);
    let r = 0.005;
    let kn = 2e3;
    let p = match law {
        LawKind::Linear => PairParams::linear(kn, 0.29 * kn, 0.3, 0.5, TangentialDamping::FromKt),
        LawKind::HertzMindlin => PairParams::hertz(&glass, &rigid(), 0.3, 0.5),
    };
    table.set(0, 1, p);
    table.set(0, 0, p);
    let dt = match law {
        LawKind::Linear => 2e-5,
        LawKind::HertzMindlin => 2e-6,
    };
    let cfg = WorldConfig::<Dim3> {
        dt,
        gravity: v3(0.0, 0.0, -9.81),
        contact: ContactOptions {
            law,
            limit_force: false,
            spring_rotation: Default::default(),
        },
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![glass, rigid()]);
    w.add_wall(
        Box::new(Plane::new(v3(0.0, 0.0, 0.0), v3(0.0, 0.0, 1.0))),
        1,
    );
    w.add_particle(particle(0, v3(0.0, 0.0, r), v3(0.0, 0.0, 0.0), r, 0));
    let m = w.mass(0);
    for _ in 0..200_000 {
        w.step().unwrap();
    }
    let delta = r - w.particles()[0].position[2];
    let expected = match law {
        LawKind::Linear => m * 9.81 / kn,
        LawKind::HertzMindlin => {
            let ys = glass.youngs_modulus / (1.0 - glass.poisson_ratio * glass.poisson_ratio);
            (m * 9.81 / (4.0 / 3.0 * ys * r.sqrt())).powf(2.0 / 3.0)
        }
    };
    (delta, expected)
}

#[test]
fn static_overlap_on_plane() {
    for law in [LawKind::Linear, LawKind::HertzMindlin] {
        let (d, e) = settle_on_plane(law);
        assert!((d / e - 1.0).abs() < 1e-6, "{law:?}: δ = {d}, expected {e}");
    }
}

/// Frictionless elastic spheres in a closed box.
fn gas_world(n: usize) -> World<Dim3> {
    let mat = Material {
        density: 2500.0,
        youngs_modulus: 1e8,
        poisson_ratio: 0.3,
    };
    let mut table = PairTable::new(2);
    let p = PairParams::linear(1e3, 300.0, 1.0, 0.0, TangentialDamping::FromKt);
    table.set(0, 0, p);
    table.set(0, 1, p);
    let r = 0.002;
    let m = 2500.0 * 4.0 / 3.0 * PI * r * r * r;
    let tc = PI * (m / 2.0 / 1e3).sqrt();
    let cfg = WorldConfig::<Dim3> {
        dt: tc / 100.0,
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![mat, mat]);
    let l = 0.05;
    for (p, nrm) in [
        ([0.0; 3], [1.0, 0.0, 0.0]),
        ([0.0; 3], [0.0, 1.0, 0.0]),
        ([0.0; 3], [0.0, 0.0, 1.0]),
        ([l; 3], [-1.0, 0.0, 0.0]),
        ([l; 3], [0.0, -1.0, 0.0]),
        ([l; 3], [0.0, 0.0, -1.0]),
    ] {
        w.add_wall(
            Box::new(Plane::new(Dim3::vec_from3(p), Dim3::vec_from3(nrm))),
            1,
        );
    }
    let mut rng = dem::rng::Rng::new(11);
    let reg = dem::packing::Region::Box {
        lo: [0.0; 3],
        hi: [l; 3],
    };
    let pos = dem::packing::random_insertion(
        &reg,
        &dem::packing::SizeDistribution::Mono { radius: r },
        n,
        3,
        &mut rng,
        100_000,
    );
    for (k, (x, rr)) in pos.into_iter().enumerate() {
        let v = v3(rng.normal(), rng.normal(), rng.normal()) * 0.3;
        w.add_particle(particle(k as u64, Dim3::vec_from3(x), v, rr, 0));
    }
    w
}

#[test]
fn elastic_gas_energy_drift() {
    let mut w = gas_world(200);
    w.prepare().unwrap();
    let e0 = w.kinetic_energy() + w.elastic_energy();
    let mut collisions_seen = 0;
    for s in 0..100_000 {
        w.step().unwrap();
        if s % 1000 == 0 {
            collisions_seen += w.contacts().len();
        }
    }
    let e1 = w.kinetic_energy() + w.elastic_energy();
    assert!(
        collisions_seen > 20,
        "the gas must actually collide ({collisions_seen})"
    );
    assert!(
        ((e1 - e0) / e0).abs() < 1e-4,
        "relative drift {}",
        (e1 - e0) / e0
    );
}

fn cluster<D: Dim>(n: usize, seed: u64) -> World<D> {
    let mat = Material {
        density: 2500.0,
        youngs_modulus: 1e8,
        poisson_ratio: 0.3,
    };
    let mut table = PairTable::new(2);
    table.set(
        0,
        0,
        PairParams::linear(1e3, 290.0, 0.5, 0.5, TangentialDamping::FromKt),
    );
    table.set(
        1,
        1,
        PairParams::linear(2e3, 400.0, 0.7, 0.3, TangentialDamping::FromKt),
    );
    table.set(
        0,
        1,
        PairParams::linear(1.5e3, 350.0, 0.6, 0.9, TangentialDamping::EqualNormal),
    );
    let cfg = WorldConfig::<D> {
        dt: 2e-5,
        mass_model: if D::D == 2 {
            MassModel::Disk { thickness: 0.001 }
        } else {
            MassModel::Sphere
        },
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![mat, mat]);
    let mut rng = dem::rng::Rng::new(seed);
    let l = 0.03;
    let reg = dem::packing::Region::Box {
        lo: [0.0; 3],
        hi: [l; 3],
    };
    let dist = dem::packing::SizeDistribution::UniformByVolume {
        r_min: 0.0012,
        r_max: 0.002,
    };
    let pos = dem::packing::random_insertion(&reg, &dist, n, D::D, &mut rng, 100_000);
    for (k, (x, r)) in pos.into_iter().enumerate() {
        // converge towards the centre so that contacts form, with spin
        let c = D::vec_from3([l / 2.0; 3]);
        let xv = D::vec_from3(x);
        let v = (c - xv) * 30.0 + D::vec_from3([rng.normal(), rng.normal(), rng.normal()]) * 0.02;
        let mut p = particle::<D>(k as u64, xv, v, r, (k % 2) as u32);
        p.omega = D::A::from_fn(|_| 50.0 * rng.normal());
        w.add_particle(p);
    }
    w
}

fn momentum_conservation<D: Dim>() {
    let mut w = cluster::<D>(300, 2);
    w.prepare().unwrap();
    let p0 = w.momentum();
    let l0 = w.angular_momentum();
    let pscale: f64 = (0..w.len()).map(|k| w.mass(k)).sum::<f64>() * 0.1;
    let lscale = pscale * 0.03;
    let mut touching = 0;
    for s in 0..4000 {
        w.step().unwrap();
        if s % 100 == 0 {
            touching = touching.max(w.contacts().len());
        }
    }
    assert!(touching > 20, "cluster must be in contact ({touching})");
    let dp = (w.momentum() - p0).norm() / pscale;
    let dl = (w.angular_momentum() - l0).norm() / lscale;
    assert!(dp < 1e-12, "linear momentum drift {dp}");
    assert!(dl < 1e-12, "angular momentum drift {dl}");
}

#[test]
fn momentum_conserved_3d() {
    momentum_conservation::<Dim3>();
}

#[test]
fn momentum_conserved_2d() {
    momentum_conservation::<Dim2>();
}

/// A sphere (or disk) launched along the inside of a rough rotating drum, no
/// gravity. A single ball cannot co-rotate rigidly (it rolls; this is why
/// Finnie et al. never saw centrifuging in 3D); what it must do is end with its
/// surface co-moving with the wall at the contact (no slip), pressed on by its
/// own centripetal force. Tangential momentum balance m ρ θ̈ = F_t, I ω̇ = F_t r
/// then gives the final centre speed v_f = (ΩR + k u₀)/(1 + k), k = m r²/I.
fn corotation<D: Dim>(mass_model: MassModel) {
    let mat = Material {
        density: 2500.0,
        youngs_modulus: 1e8,
        poisson_ratio: 0.3,
    };
    let mut table = PairTable::new(2);
    table.set(
        0,
        1,
        PairParams::linear(1e4, 2.9e3, 0.5, 1.5, TangentialDamping::FromKt),
    );
    table.set(
        0,
        0,
        PairParams::linear(1e4, 2.9e3, 0.5, 0.5, TangentialDamping::FromKt),
    );
    let (big_r, r, omega): (f64, f64, f64) = (0.04, 0.002, 15.66);
    let cfg = WorldConfig::<D> {
        dt: 5e-6,
        mass_model,
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![mat, mat]);
    let axis3 = if D::D == 2 {
        [0.0, 0.0, 1.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    w.add_wall(
        Box::new(
            Cylinder::<D>::new(D::V::zero(), D::vec_from3([1.0, 0.0, 0.0]), big_r)
                .rotating(axis3, omega),
        ),
        1,
    );
    let down = if D::D == 2 {
        [0.0, -1.0, 0.0]
    } else {
        [0.0, 0.0, -1.0]
    };
    let tangent = if D::D == 2 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let u0 = 0.2 * omega * big_r;
    let x = D::vec_from3(down) * (big_r - r);
    w.add_particle(particle::<D>(0, x, D::vec_from3(tangent) * u0, r, 0));
    let k = w.mass(0)
        * r
        * r
        * match mass_model {
            MassModel::Sphere => 1.0 / (0.4 * w.mass(0) * r * r),
            MassModel::Disk { .. } => 1.0 / (0.5 * w.mass(0) * r * r),
        };
    for _ in 0..200_000 {
        w.step().unwrap();
    }
    let c = w.contacts();
    assert_eq!(c.len(), 1, "still pressed against the wall");
    let p = w.particles()[0];
    let (pos, vel) = (D::vec_from3(p.position), D::vec_from3(p.velocity));
    // contact-point (material) velocity vs wall velocity
    let n = D::vec_from3(c[0].normal);
    let spin = D::A::from_fn(|q| if D::D == 2 { p.omega[2] } else { p.omega[q] });
    let a = r - 0.5 * c[0].overlap;
    let xc = pos - n * a;
    let wall_v = D::cross_av(D::angular_about(axis3, omega), xc);
    let material_v = vel + D::cross_av(spin, n * (-a));
    let slip = (material_v - wall_v).norm() / (omega * big_r);
    assert!(slip < 1e-4, "contact still slipping: {slip}");
    let vf = (omega * big_r + k * u0) / (1.0 + k);
    assert!(
        (vel.norm() / vf - 1.0).abs() < 1e-3,
        "centre speed {} vs {vf} (k = {k})",
        vel.norm()
    );
}

#[test]
fn sphere_in_rough_rotating_cylinder_ends_moving_with_the_wall_3d() {
    corotation::<Dim3>(MassModel::Sphere);
}

#[test]
fn disk_in_rough_rotating_circle_ends_moving_with_the_wall_2d() {
    corotation::<Dim2>(MassModel::Disk { thickness: 0.001 });
    corotation::<Dim2>(MassModel::Sphere);
}

/// A settling cluster on a plane with `threads` threads, the touching
/// pairs through the round kernel in lanes or (`scalar`) one at a time.
fn run_with_threads<D: Dim>(threads: usize, scalar: bool) -> Vec<u8> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        dem::world::force_scalar_round(scalar);
        let mut w = cluster::<D>(1500, 9);
        // (down is the last axis: z in 3D, y in 2D)
        let down = |g: f64| D::V::from_fn(|k| if k + 1 == D::D { g } else { 0.0 });
        w.cfg.gravity = down(-9.81);
        w.cfg.resort_every = 1;
        w.add_wall(Box::new(Plane::new(D::V::zero(), down(1.0))), 1);
        for _ in 0..1500 {
            w.step().unwrap();
        }
        dem::world::force_scalar_round(false);
        assert!(w.rebuilds() > 3);
        w.state_bytes()
    })
}

/// The same state bits for 1, 2 and 4 threads over a run with rebuilds,
/// re-sorts and a wall, in 3D and in 2D, and in 3D with the round lanes or
/// the scalar kernel (2D has the scalar kernel only).
#[test]
fn bitwise_identical_for_1_2_4_threads() {
    fn check<D: Dim>() {
        let a = run_with_threads::<D>(1, false);
        assert_eq!(a, run_with_threads::<D>(2, false));
        assert_eq!(a, run_with_threads::<D>(4, false));
        if D::D == 3 {
            assert_eq!(a, run_with_threads::<D>(1, true));
            assert_eq!(a, run_with_threads::<D>(2, true));
        }
    }
    check::<Dim3>();
    check::<Dim2>();
}

#[test]
fn tangential_history_survives_rebuilds_and_resorting() {
    // same sheared cluster with a huge skin (one list for the whole run) and
    // with a tiny skin + re-sorting at every rebuild: the physics must agree.
    let run = |skin: f64, resort: u32| {
        let mut w = cluster::<Dim3>(400, 4);
        w.cfg.skin = Some(skin);
        w.cfg.resort_every = resort;
        for _ in 0..2000 {
            w.step().unwrap();
        }
        (w.particles(), w.rebuilds())
    };
    let (a, ra) = run(0.05, 0);
    let (b, rb) = run(0.0001, 1);
    assert_eq!(ra, 1);
    assert!(rb > 20, "rebuilds {rb}");
    let scale = a
        .iter()
        .map(|p| Vector3::from(p.velocity).norm())
        .fold(0.0, f64::max);
    let dv = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (Vector3::from(p.velocity) - Vector3::from(q.velocity)).norm())
        .fold(0.0, f64::max);
    // Different list orders change the summation order, and the colliding
    // cluster amplifies that round-off (1.4e-7 seen); dropping the history at
    // rebuilds gives 0.68 (checked by disabling the carry), so 1e-5 separates
    // the two by orders of magnitude.
    assert!(dv / scale < 1e-5, "velocity mismatch {}", dv / scale);
}

#[test]
fn excessive_overlap_is_reported_with_step_time_particle() {
    // a very soft contact hit hard: the overlap passes 40 % of the radius
    let mat = Material {
        density: 2500.0,
        youngs_modulus: 1e8,
        poisson_ratio: 0.3,
    };
    let mut table = PairTable::new(1);
    table.set(
        0,
        0,
        PairParams::linear(10.0, 2.9, 0.9, 0.5, TangentialDamping::FromKt),
    );
    let cfg = WorldConfig::<Dim2> {
        dt: 1e-5,
        mass_model: MassModel::Sphere,
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![mat]);
    w.add_particle(particle::<Dim2>(
        7,
        Vector2::new(-0.0011, 0.0),
        Vector2::new(1.0, 0.0),
        0.001,
        0,
    ));
    w.add_particle(particle::<Dim2>(
        8,
        Vector2::new(0.0011, 0.0),
        Vector2::new(-1.0, 0.0),
        0.001,
        0,
    ));
    w.check_time_step().unwrap();
    let err = (0..10_000).find_map(|_| w.step().err()).expect("must stop");
    let msg = err.to_string();
    assert!(
        msg.contains("step")
            && msg.contains("t = ")
            && msg.contains("particle 7")
            && msg.contains("overlap")
            && msg.contains("dt ="),
        "{msg}"
    );
}

#[test]
fn non_finite_state_is_reported() {
    let mat = Material {
        density: 2500.0,
        youngs_modulus: 1e8,
        poisson_ratio: 0.3,
    };
    let mut table = PairTable::new(1);
    table.set(
        0,
        0,
        PairParams::linear(1e3, 290.0, 0.9, 0.5, TangentialDamping::FromKt),
    );
    let cfg = WorldConfig::<Dim3> {
        dt: 1e-5,
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![mat]);
    w.add_particle(particle::<Dim3>(
        3,
        v3(0.0, 0.0, 0.0),
        v3(0.0, 0.0, 0.0),
        0.001,
        0,
    ));
    w.add_particle(particle::<Dim3>(
        4,
        v3(0.01, 0.0, 0.0),
        v3(f64::NAN, 0.0, 0.0),
        0.001,
        0,
    ));
    let msg = w.step().unwrap_err().to_string();
    assert!(
        msg.contains("particle 4") && msg.contains("not finite") && msg.contains("step 1"),
        "{msg}"
    );
}

#[test]
fn time_step_above_limit_is_refused() {
    let mat = Material {
        density: 2500.0,
        youngs_modulus: 1e8,
        poisson_ratio: 0.3,
    };
    let mut table = PairTable::new(1);
    table.set(
        0,
        0,
        PairParams::linear(1e4, 2.9e3, 0.5, 0.5, TangentialDamping::FromKt),
    );
    let cfg = WorldConfig::<Dim3> {
        dt: 1.0,
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![mat]);
    w.add_particle(particle::<Dim3>(
        0,
        v3(0.0, 0.0, 0.0),
        v3(0.0, 0.0, 0.0),
        0.001,
        0,
    ));
    let err = w.check_time_step().unwrap_err().to_string();
    assert!(err.contains("stability limit"), "{err}");
    let m = w.mass(0);
    let lim = w.stability_limit();
    let z = dem::contact::damping_ratio(0.5);
    assert!((lim - 2.0 * (m / 2.0 / 1e4).sqrt() * ((1.0 + z * z).sqrt() - z)).abs() < 1e-15);
}

#[test]
fn random_packing_settles_until_the_kinetic_energy_criterion_holds() {
    // 400 lognormal spheres inserted in a box, settled under gravity with the
    // kinetic-energy criterion; the bed ends at rest, overlap-free to within
    // its static overlaps (≈ m g N_layers / kn), inside the walls
    let mat = Material {
        density: 2500.0,
        youngs_modulus: 1e8,
        poisson_ratio: 0.3,
    };
    let mut table = PairTable::new(2);
    let p = PairParams::linear(5e3, 1.45e3, 0.3, 0.5, TangentialDamping::FromKt);
    table.set(0, 0, p);
    table.set(0, 1, p);
    let cfg = WorldConfig::<Dim3> {
        dt: 2e-5,
        gravity: v3(0.0, 0.0, -9.81),
        ..Default::default()
    };
    let mut w = World::new(cfg, table, vec![mat, mat]);
    let l = 0.03;
    for (pt, nrm) in [
        ([0.0; 3], [1.0, 0.0, 0.0]),
        ([0.0; 3], [0.0, 1.0, 0.0]),
        ([0.0; 3], [0.0, 0.0, 1.0]),
        ([l; 3], [-1.0, 0.0, 0.0]),
        ([l; 3], [0.0, -1.0, 0.0]),
    ] {
        w.add_wall(
            Box::new(Plane::new(Dim3::vec_from3(pt), Dim3::vec_from3(nrm))),
            1,
        );
    }
    let dist = dem::packing::SizeDistribution::kiln(0.0012, 0.04, 1.4);
    let region = dem::packing::Region::Box {
        lo: [0.0; 3],
        hi: [l, l, 0.06],
    };
    let mut rng = dem::rng::Rng::new(21);
    let pos = dem::packing::random_insertion(&region, &dist, 200, 3, &mut rng, 100_000);
    assert_eq!(pos.len(), 200);
    for (k, (x, r)) in pos.into_iter().enumerate() {
        w.add_particle(particle(
            k as u64,
            Dim3::vec_from3(x),
            v3(0.0, 0.0, 0.0),
            r,
            0,
        ));
    }
    w.check_time_step().unwrap();
    let m = w.mass(0);
    // spec A.3's kinetic-energy criterion; the speed bound is 10x the spec's
    // CHOICE so that a rattler in a cage does not keep this test busy
    let crit = dem::packing::Settle {
        ke_per_particle: 1e-4 * m * 9.81 * 0.0012,
        max_speed: 1e-2 * (9.81f64 * 0.0012).sqrt(),
        check_every: 500,
        max_time: 3.0,
    };
    let (t, ok) = dem::packing::settle(&mut w, &crit).unwrap();
    assert!(ok, "not settled after {t} s");
    assert!(
        t > 0.1,
        "the bed must have fallen and come to rest, not stopped at once ({t} s)"
    );
    assert!(w.kinetic_energy() < crit.ke_per_particle * 200.0 && w.max_speed() < crit.max_speed);
    let ps = w.particles();
    assert!(
        ps.iter()
            .all(|p| p.position[2] > 0.0 && p.position[2] < 0.03),
        "bed must be on the floor"
    );
    let worst = w
        .contacts()
        .iter()
        .map(|c| c.overlap / 0.001)
        .fold(0.0, f64::max);
    assert!(worst < 0.02, "static overlaps stay small ({worst})");
}

/// The pair pass, the drift and the list build run their AVX2 build where
/// the CPU has it (`dem::isa`): the same operations, so the same bits as the
/// baseline build. The only test of this binary that sets the choice.
#[test]
fn avx2_and_baseline_builds_give_the_same_bits_2d_and_3d() {
    let both = || {
        (
            run_with_threads::<Dim3>(1, false),
            run_with_threads::<Dim2>(1, false),
        )
    };
    match dem::isa::with_each_build(both) {
        Some((fast, base)) => assert!(fast == base, "the AVX2 build changed the state"),
        None => eprintln!("not testable here: this CPU has no AVX2"),
    }
}

/// Each pair's parameters come from its own two species, whether every
/// particle has the same species (the pair pass then looks them up once
/// per pass) or not: a 0–0 pair pushes with k₀₀δ; a species-1 particle
/// added against it makes that pair push with k₀₁δ; a state restored into a
/// world whose particles all had species 0 takes the restored species (its
/// step gives the bits of the world it came from).
#[test]
fn pair_parameters_follow_each_pairs_species_uniform_or_not() {
    let k = [1.0e4, 3.0e4, 9.0e4]; // k₀₀, k₀₁, k₁₁
    let mut table = PairTable::new(2);
    for (a, b, kn) in [(0, 0, k[0]), (0, 1, k[1]), (1, 1, k[2])] {
        table.set(
            a,
            b,
            PairParams::linear(kn, 0.0, 1.0, 0.0, TangentialDamping::None),
        );
    }
    let m = Material {
        density: 2500.0,
        youngs_modulus: 1e9,
        poisson_ratio: 0.3,
    };
    let (r, delta) = (1e-3, 1e-5);
    let cfg = WorldConfig::<Dim3> {
        dt: 1e-9,
        gravity: v3(0.0, 0.0, 0.0),
        skin: Some(1e-4),
        ..Default::default()
    };
    let world = |species: &[u32]| {
        let mut w = World::new(cfg.clone(), table.clone(), vec![m, m]);
        for (q, &s) in species.iter().enumerate() {
            let x = q as f64 * (2.0 * r - delta);
            w.add_particle(particle(q as u64, v3(x, 0.0, 0.0), v3(0.0, 0.0, 0.0), r, s));
        }
        w.step().unwrap();
        w
    };
    // the normal force of the contact between ids a and b
    let push = |w: &World<Dim3>, a: u64, b: u64| {
        let c = w.contacts();
        let c = c
            .iter()
            .find(|c| c.i.min(c.j.unwrap()) == a && c.i.max(c.j.unwrap()) == b)
            .expect("contact");
        c.fn_mag
    };
    let near = |f: f64, kn: f64| (f / (kn * delta) - 1.0).abs() < 1e-6;
    let same = world(&[0, 0]);
    assert!(near(push(&same, 0, 1), k[0]), "{}", push(&same, 0, 1));
    // one more particle, of species 1, against particle 1
    let mut grown = world(&[0, 0]);
    grown.add_particle(particle(
        2,
        v3(2.0 * (2.0 * r - delta), 0.0, 0.0),
        v3(0.0, 0.0, 0.0),
        r,
        1,
    ));
    grown.step().unwrap();
    assert!(near(push(&grown, 0, 1), k[0]), "{}", push(&grown, 0, 1));
    assert!(near(push(&grown, 1, 2), k[1]), "{}", push(&grown, 1, 2));
    // a mixed state restored into a uniform world
    let mut mixed = world(&[0, 1]);
    assert!(near(push(&mixed, 0, 1), k[1]), "{}", push(&mixed, 0, 1));
    let mut restored = world(&[0, 0]);
    restored.restore_state(&mixed.save_state()).unwrap();
    mixed.step().unwrap();
    restored.step().unwrap();
    assert_eq!(restored.state_bytes(), mixed.state_bytes());
    assert!(
        near(push(&restored, 0, 1), k[1]),
        "{}",
        push(&restored, 0, 1)
    );
}
