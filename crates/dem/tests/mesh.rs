//! Triangle-mesh walls against analytic results (issue #11): a sphere
//! resting on, sliding and rolling across a triangulated plane feels the
//! analytic plane's normal and tangential force within 1 % at every step,
//! edges and vertices included (no jump, no lost history); a sphere in a
//! vertex pocket feels the three analytic planes; restitution against a mesh
//! is the input's within 1 % on a face, an edge and a vertex; a sphere on a
//! rotating mesh disc picks up the disc's surface velocity (2/7 of it as its
//! centre's speed once it rolls, the ball-on-a-belt result); and a bed on a
//! rotating mesh is bitwise the same for 1 and 2 threads and across a
//! checkpoint.

use dem::contact::{ContactOptions, LawKind, Material, PairParams, PairTable, TangentialDamping};
use dem::math::Dim3;
use dem::mesh::{MeshWall, TriangleMesh};
use dem::wall::{Plane, SurfaceMotion, Wall};
use dem::world::{ParticleInit, World, WorldConfig};
use nalgebra::Vector3;
use std::sync::Arc;

type V3 = Vector3<f64>;

fn v3(x: f64, y: f64, z: f64) -> V3 {
    V3::new(x, y, z)
}

/// The square [x0, x0 + n h] × [y0, y0 + n h] at height z, two triangles per
/// cell with alternating diagonals (so that vertices have valence 4 and 8),
/// normal +z.
fn grid(n: u32, h: f64, x0: f64, y0: f64) -> TriangleMesh {
    let mut v = vec![];
    for j in 0..=n {
        for i in 0..=n {
            v.push([x0 + i as f64 * h, y0 + j as f64 * h, 0.0]);
        }
    }
    let id = |i: u32, j: u32| j * (n + 1) + i;
    let mut t = vec![];
    for j in 0..n {
        for i in 0..n {
            if (i + j) % 2 == 0 {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            } else {
                t.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
                t.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
    }
    TriangleMesh::new(v, t).unwrap()
}

fn glass() -> Material {
    Material {
        density: 2500.0,
        youngs_modulus: 5e6,
        poisson_ratio: 0.25,
    }
}

fn world(law: LawKind, e: f64, mu: f64, dt: f64, g: V3) -> World<Dim3> {
    let mut table = PairTable::new(2);
    let p = match law {
        LawKind::Linear => {
            PairParams::linear(2e3, 2e3 * 2.0 / 7.0, e, mu, TangentialDamping::FromKt)
        }
        LawKind::HertzMindlin => PairParams::hertz(&glass(), &glass(), e, mu),
    };
    table.set(0, 0, p);
    table.set(0, 1, p);
    let cfg = WorldConfig::<Dim3> {
        dt,
        gravity: g,
        contact: ContactOptions {
            law,
            ..Default::default()
        },
        ..Default::default()
    };
    World::new(cfg, table, vec![glass(), glass()])
}

fn sphere(id: u64, x: V3, v: V3, w: V3, r: f64) -> ParticleInit<Dim3> {
    ParticleInit {
        id,
        position: x,
        velocity: v,
        omega: w,
        radius: r,
        species: 0,
        tag: 0,
    }
}

/// (normal force, tangential force vector) of particle 0's wall contacts,
/// summed, and how many there are.
fn wall_force(w: &World<Dim3>) -> (f64, V3, usize) {
    let mut fnm = 0.0;
    let mut ft = V3::zeros();
    let mut n = 0;
    for c in w.contacts() {
        if c.j.is_none() {
            fnm += c.fn_mag;
            ft += V3::from(c.ft);
            n += 1;
        }
    }
    (fnm, ft, n)
}

/// Runs the same sphere against an analytic wall set and a mesh one and
/// compares their contact forces at every step: within `tol` × the force
/// scale, one mesh contact per analytic contact.
fn compare_with_analytic(
    law: LawKind,
    analytic: Vec<Box<dyn Wall<Dim3>>>,
    meshes: Vec<Box<dyn Wall<Dim3>>>,
    start: ParticleInit<Dim3>,
    g: V3,
    steps: usize,
    mu: f64,
) -> (usize, f64) {
    let dt = 2e-5;
    let mut a = world(law, 0.5, mu, dt, g);
    let mut b = world(law, 0.5, mu, dt, g);
    for wall in analytic {
        a.add_wall(wall, 1);
    }
    for wall in meshes {
        b.add_wall(wall, 1);
    }
    a.add_particle(start);
    b.add_particle(start);
    let scale = a.mass(0) * g.norm();
    let mut touching = 0;
    let mut worst = 0.0f64;
    for s in 0..steps {
        a.step().unwrap();
        b.step().unwrap();
        let (fa, ta, na) = wall_force(&a);
        let (fb, tb, nb) = wall_force(&b);
        assert_eq!(na, nb, "contacts at step {s}: analytic {na}, mesh {nb}");
        if na > 0 {
            touching += 1;
        }
        let d = ((fa - fb).abs()).max((ta - tb).norm()) / scale;
        worst = worst.max(d);
        assert!(
            d < 0.01,
            "step {s}: analytic ({fa:.6e}, {ta:?}), mesh ({fb:.6e}, {tb:?})"
        );
    }
    (touching, worst)
}

fn plane_z0() -> Vec<Box<dyn Wall<Dim3>>> {
    vec![Box::new(Plane::new(v3(0.0, 0.0, 0.0), v3(0.0, 0.0, 1.0)))]
}

/// A grid of about 0.4 m × 0.4 m with a vertex at the origin.
fn grid_z0(h: f64) -> Vec<Box<dyn Wall<Dim3>>> {
    let n = 2 * (0.2 / h) as u32;
    let x0 = -(n as f64 / 2.0) * h;
    vec![Box::new(MeshWall::new(Arc::new(grid(n, h, x0, x0))))]
}

#[test]
fn a_sphere_sliding_and_rolling_across_a_triangulated_plane_feels_the_analytic_plane() {
    // r = 5 mm on triangles of 7 mm: it crosses faces, edges and vertices
    // while sliding (μ = 0.3) and, once rolling, with a sticking spring
    let r = 0.005;
    for law in [LawKind::Linear, LawKind::HertzMindlin] {
        let start = sphere(
            0,
            v3(-0.1, -0.03, r * 0.999),
            v3(0.8, 0.25, 0.0),
            V3::zeros(),
            r,
        );
        let (touching, worst) = compare_with_analytic(
            law,
            plane_z0(),
            grid_z0(0.007),
            start,
            v3(0.0, 0.0, -9.81),
            12_000,
            0.3,
        );
        assert_eq!(touching, 12_000, "{law:?}");
        // far inside the 1 % the issue asks: the mesh gives the plane's force
        assert!(worst < 1e-6, "{law:?}: worst {worst:e}");
    }
}

#[test]
fn a_sphere_resting_on_a_vertex_or_an_edge_feels_the_analytic_plane() {
    let r = 0.005;
    // on a vertex of valence 8, on a diagonal edge, on an axis edge
    for (x, y) in [(0.0, 0.0), (0.0035, 0.0035), (0.0035, 0.0)] {
        let start = sphere(0, v3(x, y, r * 0.999), V3::zeros(), V3::zeros(), r);
        let (touching, worst) = compare_with_analytic(
            LawKind::HertzMindlin,
            plane_z0(),
            grid_z0(0.007),
            start,
            v3(0.0, 0.0, -9.81),
            5_000,
            0.3,
        );
        assert_eq!(touching, 5_000);
        assert!(worst < 1e-6, "at ({x}, {y}): worst {worst:e}");
    }
}

#[test]
fn a_sphere_in_a_vertex_pocket_feels_the_three_analytic_planes() {
    // the inside corner of a box at the origin: three triangulated faces
    // meeting at one vertex, gravity into the corner
    let mut v = vec![];
    let mut t = vec![];
    let h = 0.01;
    let n = 4u32;
    for axis in 0..3 {
        let base = v.len() as u32;
        for j in 0..=n {
            for i in 0..=n {
                let mut p = [0.0; 3];
                p[(axis + 1) % 3] = i as f64 * h;
                p[(axis + 2) % 3] = j as f64 * h;
                v.push(p);
            }
        }
        let id = |i: u32, j: u32| base + j * (n + 1) + i;
        for j in 0..n {
            for i in 0..n {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
    }
    // the three faces share their edges' vertices: weld equal coordinates
    let mut uniq: Vec<[f64; 3]> = vec![];
    let mut map = vec![];
    for p in &v {
        match uniq.iter().position(|q| q == p) {
            Some(k) => map.push(k as u32),
            None => {
                map.push(uniq.len() as u32);
                uniq.push(*p);
            }
        }
    }
    let t: Vec<[u32; 3]> = t.iter().map(|tr| tr.map(|i| map[i as usize])).collect();
    let mesh = TriangleMesh::new(uniq, t).unwrap();
    let analytic: Vec<Box<dyn Wall<Dim3>>> = (0..3)
        .map(|k| {
            let mut nrm = [0.0; 3];
            nrm[k] = 1.0;
            Box::new(Plane::new(V3::zeros(), V3::from(nrm))) as Box<dyn Wall<Dim3>>
        })
        .collect();
    let r = 0.005;
    let g = v3(-1.0, -1.0, -1.0).normalize() * 9.81;
    let start = sphere(0, v3(r, r, r) * 0.999, V3::zeros(), V3::zeros(), r);
    let (touching, worst) = compare_with_analytic(
        LawKind::Linear,
        analytic,
        vec![Box::new(MeshWall::new(Arc::new(mesh)))],
        start,
        g,
        20_000,
        0.3,
    );
    assert_eq!(touching, 20_000);
    assert!(worst < 1e-6, "worst {worst:e}");
}

/// Rebound speed ratio of a normal impact at `(x, y)` on the grid.
fn rebound(law: LawKind, e: f64, x: f64, y: f64) -> f64 {
    let r = 0.005;
    let dt = match law {
        LawKind::Linear => 1e-5,
        LawKind::HertzMindlin => 1e-6,
    };
    let mut w = world(law, e, 0.3, dt, V3::zeros());
    for wall in grid_z0(0.007) {
        w.add_wall(wall, 1);
    }
    w.add_particle(sphere(
        0,
        v3(x, y, r * 1.01),
        v3(0.0, 0.0, -0.5),
        V3::zeros(),
        r,
    ));
    let mut touched = false;
    for _ in 0..2_000_000 {
        w.step().unwrap();
        let n = wall_force(&w).2;
        assert!(n <= 1, "two contacts for one impact");
        if n == 1 {
            touched = true;
        } else if touched {
            break;
        }
    }
    assert!(touched);
    w.particles()[0].velocity[2] / 0.5
}

#[test]
fn restitution_against_a_mesh_is_the_input_on_faces_edges_and_vertices() {
    for law in [LawKind::Linear, LawKind::HertzMindlin] {
        for e in [0.3, 0.8] {
            for (x, y) in [(0.0021, 0.0049), (0.0035, 0.0035), (0.0, 0.0)] {
                let got = rebound(law, e, x, y);
                assert!(
                    (got - e).abs() < 0.01 * e,
                    "{law:?} e = {e} at ({x}, {y}): {got}"
                );
            }
        }
    }
}

#[test]
fn a_sphere_on_a_rotating_mesh_disc_picks_up_the_surface_velocity() {
    // a triangulated disc (fan of 64 triangles, radius 0.2 m) turning at
    // Ω = 2 rad/s about z; a sphere put at rest at ρ = 0.1 m slides until it
    // rolls: its contact point then moves with the disc, and its centre at
    // 2/7 of the disc's speed there (impulse balance of a ball on a belt)
    let (omega, rho, r) = (2.0, 0.1, 0.005);
    let mut v = vec![[0.0, 0.0, 0.0]];
    let k = 64;
    for i in 0..k {
        let a = i as f64 * std::f64::consts::TAU / k as f64;
        v.push([0.2 * a.cos(), 0.2 * a.sin(), 0.0]);
    }
    let t: Vec<[u32; 3]> = (0..k as u32)
        .map(|i| [0, 1 + i, 1 + (i + 1) % k as u32])
        .collect();
    let disc = MeshWall::new(Arc::new(TriangleMesh::new(v, t).unwrap())).moving(
        [0.0, 0.0, 0.0],
        [0.0, 0.0, omega],
        [0.0, 0.0, 0.0],
    );
    let mut w = world(LawKind::Linear, 0.5, 0.5, 2e-5, v3(0.0, 0.0, -9.81));
    w.add_wall(Box::new(disc), 1);
    w.add_particle(sphere(
        0,
        v3(rho, 0.0, r * 0.999),
        V3::zeros(),
        V3::zeros(),
        r,
    ));
    // slip lasts (2/7) Ω ρ / (μ g) ≈ 12 ms; look at 40 ms
    for _ in 0..2_000 {
        w.step().unwrap();
    }
    let p = w.particles()[0];
    let x = V3::from(p.position);
    let vel = V3::from(p.velocity);
    let spin = V3::from(p.omega);
    let surface = v3(0.0, 0.0, omega).cross(&v3(x.x, x.y, 0.0));
    let contact = vel + spin.cross(&v3(0.0, 0.0, -r));
    assert!(
        (contact - surface).norm() < 0.01 * surface.norm(),
        "contact point {contact:?}, surface {surface:?}"
    );
    let want = 2.0 / 7.0 * omega * rho;
    assert!(
        (vel.norm() - want).abs() < 0.01 * want,
        "centre speed {} vs 2/7 Ω ρ = {want}",
        vel.norm()
    );
    // and the same as an analytic plane with the same surface motion
    let mut a = world(LawKind::Linear, 0.5, 0.5, 2e-5, v3(0.0, 0.0, -9.81));
    let mut plane = Plane::new(V3::zeros(), v3(0.0, 0.0, 1.0));
    plane.set_motion(SurfaceMotion {
        center: V3::zeros(),
        omega: v3(0.0, 0.0, omega),
        velocity: V3::zeros(),
    });
    a.add_wall(Box::new(plane), 1);
    a.add_particle(sphere(
        0,
        v3(rho, 0.0, r * 0.999),
        V3::zeros(),
        V3::zeros(),
        r,
    ));
    for _ in 0..2_000 {
        a.step().unwrap();
    }
    let q = a.particles()[0];
    assert!((V3::from(q.velocity) - vel).norm() < 1e-6 * want);
}

/// A bed of spheres poured into a turning triangulated bowl (a square tray
/// tilted 10°, rotating about its normal), stepped with `threads` threads;
/// with `restart`, saved and restored into a fresh world half-way.
fn bed_on_a_rotating_mesh(threads: usize, restart: bool) -> Vec<u8> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let build = || {
            let mut w = world(LawKind::HertzMindlin, 0.5, 0.4, 5e-6, v3(0.0, 0.0, -9.81));
            let tilt = 10f64.to_radians();
            let tray = MeshWall::new(Arc::new(grid(20, 0.01, -0.1, -0.1))).moving(
                [0.0, 0.0, 0.0],
                [0.0, 8.0 * tilt.sin(), 8.0 * tilt.cos()],
                [0.0, 0.0, 0.0],
            );
            w.add_wall(Box::new(tray), 1);
            let mut id = 0;
            for i in 0..14 {
                for j in 0..14 {
                    for k in 0..6 {
                        let x = v3(
                            -0.0715 + i as f64 * 0.011,
                            -0.0715 + j as f64 * 0.011,
                            0.0055 + k as f64 * 0.011,
                        );
                        let r = 0.0045 + 0.0004 * ((id % 3) as f64);
                        w.add_particle(sphere(id, x, V3::zeros(), V3::zeros(), r));
                        id += 1;
                    }
                }
            }
            w
        };
        let mut w = build();
        for _ in 0..4_000 {
            w.step().unwrap();
        }
        if restart {
            let bytes = w.save_state();
            w = build();
            w.restore_state(&bytes).unwrap();
        }
        for _ in 0..4_000 {
            w.step().unwrap();
        }
        assert!(w.contacts().iter().any(|c| c.j.is_none()));
        assert!(w.rebuilds() > 2);
        w.state_bytes()
    })
}

#[test]
fn a_bed_on_a_rotating_mesh_is_bitwise_the_same_for_1_and_2_threads_and_across_a_checkpoint() {
    let a = bed_on_a_rotating_mesh(1, false);
    assert_eq!(a, bed_on_a_rotating_mesh(2, false));
    assert_eq!(a, bed_on_a_rotating_mesh(2, true));
}

/// The mesh contacts (`features_range`) and the rest of the step in their
/// AVX2 and baseline builds (`dem::isa`): the same bits. The only test of
/// this binary that sets the choice.
#[test]
fn avx2_and_baseline_builds_give_the_same_bits_on_a_mesh() {
    match dem::isa::with_each_build(|| bed_on_a_rotating_mesh(1, false)) {
        Some((fast, base)) => assert!(fast == base, "the AVX2 build changed the state"),
        None => eprintln!("not testable here: this CPU has no AVX2"),
    }
}
