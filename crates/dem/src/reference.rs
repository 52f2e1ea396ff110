//! Reference problems that are part of the engine's contract: the rotating
//! drum of `shared/bench/README.md`, set up with exactly the contact constants
//! of the LIGGGHTS deck, so that `repro bench drum` and LIGGGHTS time the same
//! physics.

use crate::contact::{ContactOptions, LawKind, Material, PairParams, PairTable, TangentialDamping};
use crate::driver::Driver;
use crate::error::DemError;
use crate::math::{Dim, Dim3};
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
    pub fn world(&self, model: DrumModel) -> World<Dim3> {
        let (table, contact, dt, mats) = self.contact(model);
        let cfg = WorldConfig::<Dim3> {
            dt,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            contact,
            skin: Some(0.0005),
            ..Default::default()
        };
        let mut w = World::new(cfg, table, mats);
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
