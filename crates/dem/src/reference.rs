//! Reference problems that are part of the engine's contract: the rotating
//! drum of `shared/bench/README.md`, set up with exactly the contact constants
//! of the LIGGGHTS deck, so that `repro bench drum` and LIGGGHTS time the same
//! physics.

use crate::contact::{ContactOptions, LawKind, Material, PairParams, PairTable, TangentialDamping};
use crate::driver::Driver;
use crate::error::DemError;
use crate::math::{Dim, Dim3};
use crate::mesh::{MeshWall, TriangleMesh};
use crate::packing::{Region, SizeDistribution, random_insertion};
use crate::rng::Rng;
use crate::wall::{Cylinder, Plane, SurfaceMotion};
use crate::world::{ParticleInit, World, WorldConfig};
use nalgebra::Vector3;

/// Contact law of the drum benchmark.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum DrumModel {
    /// LIGGGHTS `model hooke tangential history`, Y = 1e7 Pa, characteristic velocity 1 m/s, dt = 1e-5 s.
    Hooke,
    /// LIGGGHTS `model hertz tangential history`, Y = 5e8 Pa, dt = 2e-6 s.
    Hertz,
}

/// The reference drum (bench/README.md): R = 40 mm, L = 80 mm (x = 0…L),
/// 16,000 spheres r = 1 mm, ρ = 2500, e = 0.71, μ = 0.5 (particles), 1.5 (walls),
/// skin 0.5 mm, Fr = 1.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ReferenceDrum {
    pub radius: f64,
    pub length: f64,
    pub particles: usize,
    pub particle_radius: f64,
    pub density: f64,
    pub omega: f64,
}

impl Default for ReferenceDrum {
    fn default() -> Self {
        let radius: f64 = 0.040;
        ReferenceDrum {
            radius,
            length: 0.080,
            particles: 16_000,
            particle_radius: 0.001,
            density: 2500.0,
            omega: (9.81 / radius).sqrt(),
        }
    }
}

impl ReferenceDrum {
    /// LIGGGHTS hooke stiffness from Y*, R*, m* and a characteristic velocity V
    /// (bench/liggghts/params.py): kn = 16/15 √R* Y* (15 m* V²/(16 √R* Y*))^{1/5}.
    fn hooke_kn(y: f64, nu: f64, rstar: f64, mstar: f64) -> f64 {
        let ys = 1.0 / (2.0 * (1.0 - nu * nu) / y);
        16.0 / 15.0 * rstar.sqrt() * ys * (15.0 * mstar / (16.0 * rstar.sqrt() * ys)).powf(0.2)
    }

    fn mass(&self) -> f64 {
        self.density * 4.0 / 3.0 * std::f64::consts::PI * self.particle_radius.powi(3)
    }

    /// Pair table (species 0 = particles, 1 = walls), options and time step.
    pub fn contact(&self, model: DrumModel) -> (PairTable, ContactOptions, f64, Vec<Material>) {
        let (e, mu_pp, mu_pw) = (0.71, 0.5, 1.5);
        let mut t = PairTable::new(2);
        let r = self.particle_radius;
        let m = self.mass();
        match model {
            DrumModel::Hooke => {
                let mat = Material {
                    density: self.density,
                    youngs_modulus: 1e7,
                    poisson_ratio: 0.3,
                };
                for (a, b, rs, ms, mu) in [(0, 0, r / 2.0, m / 2.0, mu_pp), (0, 1, r, m, mu_pw)] {
                    let kn = Self::hooke_kn(1e7, 0.3, rs, ms);
                    t.set(
                        a,
                        b,
                        PairParams::linear(
                            kn,
                            2.0 / 7.0 * kn,
                            e,
                            mu,
                            TangentialDamping::EqualNormal,
                        ),
                    );
                }
                (
                    t,
                    ContactOptions {
                        law: LawKind::Linear,
                        limit_force: false,
                        spring_rotation: Default::default(),
                    },
                    1e-5,
                    vec![mat, mat],
                )
            }
            DrumModel::Hertz => {
                let mat = Material {
                    density: self.density,
                    youngs_modulus: 5e8,
                    poisson_ratio: 0.3,
                };
                t.set(0, 0, PairParams::hertz(&mat, &mat, e, mu_pp));
                t.set(0, 1, PairParams::hertz(&mat, &mat, e, mu_pw));
                (
                    t,
                    ContactOptions {
                        law: LawKind::HertzMindlin,
                        limit_force: false,
                        spring_rotation: Default::default(),
                    },
                    2e-6,
                    vec![mat, mat],
                )
            }
        }
    }

    /// Empty drum with walls at rest, for `model`.
    /// The drum's world without walls: the contact model, Δt, gravity and
    /// the 0.5 mm skin of the LIGGGHTS deck.
    fn empty_world(&self, model: DrumModel) -> World<Dim3> {
        let (table, contact, dt, mats) = self.contact(model);
        let cfg = WorldConfig::<Dim3> {
            dt,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            contact,
            skin: Some(0.0005),
            ..Default::default()
        };
        World::new(cfg, table, mats)
    }

    pub fn world(&self, model: DrumModel) -> World<Dim3> {
        let mut w = self.empty_world(model);
        let o = Vector3::zeros();
        let x = Vector3::new(1.0, 0.0, 0.0);
        w.add_wall(Box::new(Cylinder::<Dim3>::new(o, x, self.radius)), 1);
        w.add_wall(Box::new(Plane::<Dim3>::new(o, x)), 1);
        w.add_wall(
            Box::new(Plane::<Dim3>::new(Vector3::new(self.length, 0.0, 0.0), -x)),
            1,
        );
        w
    }

    /// Set every wall spinning about the drum axis at `omega`.
    pub fn spin(&self, w: &mut World<Dim3>, omega: f64) {
        let m = SurfaceMotion::<Dim3> {
            center: Vector3::zeros(),
            omega: Vector3::new(omega, 0.0, 0.0),
            velocity: Vector3::zeros(),
        };
        for k in 0..w.walls().len() {
            w.wall_mut(k).set_motion(m);
        }
    }

    /// The drum as triangle meshes, the geometry of shared/bench's
    /// `make_drum_stl.py` (its defaults: `n_theta` = 72, `n_x` = 24, `cap_h`
    /// = 4 mm): the mantle is an `n_theta` × `n_x` grid of quads split in
    /// two with alternating diagonals; each end cap is a disc triangulated as
    /// concentric rings of spacing ≈ `cap_h` with about 2πr/`cap_h` points
    /// each (at least 6), neighbouring rings zipped by angle. One mesh holds
    /// mantle and caps, welded along the rims.
    pub fn drum_mesh(&self, n_theta: usize, n_x: usize, cap_h: f64) -> TriangleMesh {
        use std::f64::consts::TAU;
        let (r, l) = (self.radius, self.length);
        let mut v: Vec<[f64; 3]> = vec![];
        let mut t: Vec<[u32; 3]> = vec![];
        // mantle: vertex (i, k) at angle 2π i / n_theta, x = L k / n_x
        let mid = |i: usize, k: usize| (k * n_theta + i % n_theta) as u32;
        for k in 0..=n_x {
            for i in 0..n_theta {
                let th = TAU * i as f64 / n_theta as f64;
                v.push([l * k as f64 / n_x as f64, r * th.cos(), r * th.sin()]);
            }
        }
        for k in 0..n_x {
            for i in 0..n_theta {
                let (a, b) = (mid(i, k), mid(i + 1, k));
                let (c, d) = (mid(i + 1, k + 1), mid(i, k + 1));
                if (i + k) % 2 == 0 {
                    t.extend([[a, c, b], [a, d, c]]);
                } else {
                    t.extend([[a, d, b], [b, d, c]]);
                }
            }
        }
        // caps: rings j = 1..n_r of radius j dr; the outer ring is the
        // mantle's rim (n_theta points), so that the caps weld to it
        let n_r = ((r / cap_h).round() as usize).max(1);
        let dr = r / n_r as f64;
        for (x, k) in [(0.0, 0usize), (l, n_x)] {
            let centre = v.len() as u32;
            v.push([x, 0.0, 0.0]);
            // (first vertex, count, angle offset) per ring
            let mut rings: Vec<(u32, usize, f64)> = vec![(centre, 1, 0.0)];
            for j in 1..=n_r {
                if j == n_r {
                    rings.push((mid(0, k), n_theta, 0.0));
                    break;
                }
                let rj = j as f64 * dr;
                let m = ((TAU * rj / cap_h).round() as usize).max(6);
                let off = 0.5 * (j % 2) as f64 * TAU / m as f64;
                let first = v.len() as u32;
                for q in 0..m {
                    let a = off + TAU * q as f64 / m as f64;
                    v.push([x, rj * a.cos(), rj * a.sin()]);
                }
                rings.push((first, m, off));
            }
            let at = |ring: &(u32, usize, f64), q: usize| ring.0 + (q % ring.1) as u32;
            let angle =
                |ring: &(u32, usize, f64), q: usize| ring.2 + TAU * q as f64 / ring.1 as f64;
            let mut cap = vec![];
            let first = &rings[1];
            for q in 0..first.1 {
                cap.push([centre, at(first, q), at(first, q + 1)]);
            }
            for j in 2..rings.len() {
                let (inner, outer) = (&rings[j - 1], &rings[j]);
                let (mut a, mut b) = (0, 0);
                while a < inner.1 || b < outer.1 {
                    if b >= outer.1 || (a < inner.1 && angle(inner, a + 1) <= angle(outer, b + 1)) {
                        cap.push([at(inner, a), at(outer, b), at(inner, a + 1)]);
                        a += 1;
                    } else {
                        cap.push([at(inner, a), at(outer, b), at(outer, b + 1)]);
                        b += 1;
                    }
                }
            }
            t.extend(cap);
        }
        TriangleMesh::new(v, t).expect("the drum mesh is well formed")
    }

    /// [`ReferenceDrum::world`] with the drum as one triangle mesh
    /// ([`ReferenceDrum::drum_mesh`]) instead of the analytic cylinder and
    /// end planes; [`ReferenceDrum::spin`] rotates the mesh itself.
    pub fn mesh_world(&self, model: DrumModel, mesh: TriangleMesh) -> World<Dim3> {
        let mut w = self.empty_world(model);
        w.add_wall(Box::new(MeshWall::new(std::sync::Arc::new(mesh))), 1);
        w
    }

    /// Fill (random insertion below z = 15 mm, 2.5 mm from the walls, as the
    /// LIGGGHTS deck), settle `settle_steps` Hooke steps, spin up for
    /// `spin_steps` at Fr = 1; then switch to `model`.
    pub fn prepared(
        &self,
        model: DrumModel,
        seed: u64,
        settle_steps: u64,
        spin_steps: u64,
    ) -> Result<World<Dim3>, DemError> {
        let mut w = self.world(DrumModel::Hooke);
        let region = Region::Cylinder {
            center: [0.0; 3],
            axis: 0,
            radius: self.radius - 0.0025,
            lo: 0.0025,
            hi: self.length - 0.0025,
            max_height: 0.015,
        };
        let mut rng = Rng::new(seed);
        let pos = random_insertion(
            &region,
            &SizeDistribution::Mono {
                radius: self.particle_radius,
            },
            self.particles,
            3,
            &mut rng,
            1_000_000,
        );
        if pos.len() < self.particles {
            return Err(DemError::Setup(format!(
                "could only insert {} of {} particles",
                pos.len(),
                self.particles
            )));
        }
        for (k, (p, r)) in pos.into_iter().enumerate() {
            w.add_particle(ParticleInit {
                id: k as u64,
                position: Dim3::vec_from3(p),
                velocity: Vector3::zeros(),
                omega: Vector3::zeros(),
                radius: r,
                species: 0,
                tag: 0,
            });
        }
        Driver::new().run(&mut w, Some(settle_steps))?;
        self.spin(&mut w, self.omega);
        Driver::new().run(&mut w, Some(spin_steps))?;
        self.use_model(&mut w, model)?;
        Ok(w)
    }

    /// The drum made longer to hold `n` particles at this drum's fill: its
    /// length scaled by `n` / [`ReferenceDrum::particles`], filled with
    /// copies of `bed` (a prepared bed of this drum: settled and rotating)
    /// laid end to end along the axis, the copies' particles taken in
    /// order of their axial position up to `n` (the last copy may be cut).
    /// Positions, velocities and spins are copied; springs start anew, and
    /// the end planes of the inner copies are gone: the seams relax in the
    /// warm steps. Every cross-section away from the seams then holds the
    /// same bed at the same Fr, so the physics per particle, and with it
    /// the work per particle-step, is that of the reference drum (the
    /// scaling benchmark of `repro bench drum --particles`).
    /// Returns the longer drum (walls spinning at [`ReferenceDrum::omega`])
    /// and its world.
    pub fn lengthened(
        &self,
        bed: &World<Dim3>,
        n: usize,
        model: DrumModel,
    ) -> Result<(ReferenceDrum, World<Dim3>), DemError> {
        let base = bed.particles();
        if base.is_empty() {
            return Err(DemError::Setup("the bed to repeat is empty".into()));
        }
        let copies = n.div_ceil(base.len());
        let mut all: Vec<(f64, usize, usize)> = (0..copies)
            .flat_map(|c| {
                let l = self.length;
                base.iter()
                    .enumerate()
                    .map(move |(k, p)| (p.position[0] + c as f64 * l, c, k))
            })
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        all.truncate(n);
        let r_max = base.iter().map(|p| p.radius).fold(0.0, f64::max);
        let x_max = all.last().map_or(0.0, |a| a.0);
        let long = ReferenceDrum {
            length: (self.length * n as f64 / base.len() as f64).max(x_max + r_max),
            particles: n,
            ..*self
        };
        let mut w = long.world(model);
        for (id, &(x, _, k)) in all.iter().enumerate() {
            let p = &base[k];
            w.add_particle(ParticleInit {
                id: id as u64,
                position: Vector3::new(x, p.position[1], p.position[2]),
                ..p.into()
            });
        }
        long.spin(&mut w, long.omega);
        Ok((long, w))
    }

    /// Switch a bed prepared with the Hooke law (as [`ReferenceDrum::prepared`]
    /// does it, and as `repro bench drum` keeps it) to `model`.
    pub fn use_model(&self, w: &mut World<Dim3>, model: DrumModel) -> Result<(), DemError> {
        if model != DrumModel::Hooke {
            let (table, contact, dt, mats) = self.contact(model);
            w.table = table;
            w.materials = mats;
            w.cfg.contact = contact;
            w.set_dt(dt);
            w.check_time_step()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_drum_mesh_is_closed_and_has_the_script_s_mantle() {
        let d = ReferenceDrum::default();
        let m = d.drum_mesh(72, 24, 0.004);
        let mantle = 72 * 24 * 2;
        // caps: a fan of 6, then rings of 6, 13, 19, 25, 31, 38, 44, 50, 57
        // points and the mantle's rim of 72, zipped: 638 triangles each
        assert_eq!(m.triangles().len(), mantle + 2 * 638);
        // closed: every edge has exactly two triangles
        let mut edges = std::collections::BTreeMap::new();
        for t in m.triangles() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        assert!(edges.values().all(|&c| c == 2));
        // every vertex on the mantle or a cap, inside the drum
        for p in m.vertices() {
            let rho = (p[1] * p[1] + p[2] * p[2]).sqrt();
            assert!(rho <= d.radius * (1.0 + 1e-12));
            assert!(p[0] == 0.0 || p[0] == d.length || (rho - d.radius).abs() < 1e-12);
        }
    }

    #[test]
    fn a_lengthened_drum_repeats_the_bed_along_the_axis_at_the_same_fill() {
        // a 100-particle "bed" on a line through the drum
        let d = ReferenceDrum {
            particles: 100,
            ..Default::default()
        };
        let mut bed = d.world(DrumModel::Hooke);
        for k in 0..100u64 {
            bed.add_particle(ParticleInit {
                id: 99 - k,
                position: Vector3::new(0.0004 + 0.0008 * k as f64, 0.001 * (k % 7) as f64, -0.02),
                velocity: Vector3::new(0.0, 0.1 * k as f64, 0.0),
                omega: Vector3::zeros(),
                radius: 0.0003,
                species: 0,
                tag: k as u32,
            });
        }
        let (long, w) = d.lengthened(&bed, 250, DrumModel::Hooke).unwrap();
        assert_eq!(w.len(), 250);
        assert_eq!(long.particles, 250);
        assert!(
            (long.length - 2.5 * d.length).abs() < 1e-12,
            "{}",
            long.length
        );
        let ps = w.particles();
        // copy c of bed particle k sits at x_k + c L, with its y, z, velocity
        let base = bed.particles();
        for (n, p) in ps.iter().enumerate() {
            let (c, k) = (n / 100, n % 100);
            let b = base.iter().find(|b| b.tag == k as u32).unwrap();
            assert!((p.position[0] - (b.position[0] + c as f64 * d.length)).abs() < 1e-12);
            assert_eq!(
                (p.position[1], p.position[2]),
                (b.position[1], b.position[2])
            );
            assert_eq!(p.velocity, b.velocity);
            assert!(p.position[0] < long.length);
        }
        // the same walls as the reference drum: mantle and two end planes
        assert_eq!(w.walls().len(), 3);
    }

    #[test]
    fn hooke_constants_match_the_liggghts_deck() {
        // bench/README: particle–particle kn = 1090.8, particle–wall kn = 1653.4 N/m, γ = 1.6381e-2, 2.8521e-2
        let d = ReferenceDrum::default();
        let (t, _, _, _) = d.contact(DrumModel::Hooke);
        let m = d.mass();
        let pp = t.get(0, 0);
        let pw = t.get(0, 1);
        assert!((pp.kn / 1090.8 - 1.0).abs() < 1e-4, "{}", pp.kn);
        assert!((pw.kn / 1653.4 - 1.0).abs() < 1e-4, "{}", pw.kn);
        assert!((pp.kt / 311.7 - 1.0).abs() < 2e-4);
        assert!((pp.cn * (m / 2.0).sqrt() / 1.6381e-2 - 1.0).abs() < 1e-4);
        assert!((pw.cn * m.sqrt() / 2.8521e-2 - 1.0).abs() < 1e-4);
        assert_eq!(pw.ct, pw.cn);
    }
}
