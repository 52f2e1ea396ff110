//! What leaves the engine: particles and contacts in id order, contact
//! counts, energies and momenta (fixed-order sums), and the state bytes that
//! `state_hash` hashes.

use super::World;
use crate::contact::LawKind;
use crate::math::{Dim, Vector};
use crate::neighbor::CHUNK;
use rayon::prelude::*;

/// One particle in an output frame (ordered by id), padded to 3D.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ParticleState {
    pub id: u64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub omega: [f64; 3],
    pub radius: f64,
    pub species: u32,
    pub tag: u32,
}

/// A 3D particle as it was output, to add to another world (the same id,
/// state and labels).
impl From<&ParticleState> for super::ParticleInit<crate::math::Dim3> {
    fn from(p: &ParticleState) -> Self {
        super::ParticleInit {
            id: p.id,
            position: p.position.into(),
            velocity: p.velocity.into(),
            omega: p.omega.into(),
            radius: p.radius,
            species: p.species,
            tag: p.tag,
        }
    }
}

/// One contact in a contact snapshot.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ContactState {
    /// Id of particle i (force below acts on i).
    pub i: u64,
    /// Id of particle j, or `None` for a wall contact.
    pub j: Option<u64>,
    /// Wall index for a wall contact.
    pub wall: Option<u32>,
    pub point: [f64; 3],
    /// Unit normal from j (or the wall) to i.
    pub normal: [f64; 3],
    /// Branch vector from i's centre to j's centre (wall: to the contact point, ×2).
    pub branch: [f64; 3],
    pub overlap: f64,
    /// Normal force magnitude (positive repulsive).
    pub fn_mag: f64,
    /// Tangential force vector on i.
    pub ft: [f64; 3],
    pub sliding: bool,
}

/// Chunk sums in a fixed order: bitwise independent of the thread count.
fn fixed_sum<T: Send + Sync + Copy + std::ops::Add<Output = T>>(
    n: usize,
    zero: T,
    f: impl Fn(usize) -> T + Sync + Send,
) -> T {
    let partial: Vec<T> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut s = zero;
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                s = s + f(i);
            }
            s
        })
        .collect();
    partial.into_iter().fold(zero, |a, b| a + b)
}

impl<D: Dim> World<D> {
    /// Number of touching contacts (particles and walls) of every particle at
    /// the last evaluation, in id order (0 = airborne).
    pub fn contact_counts(&self) -> Vec<u32> {
        let n = self.len();
        let mut c = vec![0u32; n];
        for i in 0..n {
            for k in self.nl.start[i] as usize..self.nl.start.get(i + 1).map_or(0, |&s| s as usize)
            {
                if self.pflags[k] & 1 != 0 {
                    c[i] += 1;
                    c[self.nl.j[k] as usize] += 1;
                }
            }
        }
        let nw = self.walls.len();
        for (q, &t) in self.wall_touch.iter().enumerate() {
            c[q / nw.max(1)] += t as u32;
        }
        for (k, fc) in self.feat.iter().enumerate() {
            c[k] += fc.len() as u32;
        }
        self.by_id().into_iter().map(|k| c[k]).collect()
    }

    /// Per particle, in id order: did it touch another particle or a wall
    /// (overlap > 0) at some force evaluation since the flags were last
    /// cleared? Sees contacts that begin and end between two samples, which
    /// [`World::contact_counts`] (the last evaluation only) misses.
    pub fn touched(&self) -> Vec<bool> {
        self.by_id()
            .into_iter()
            .map(|k| self.touched[k] != 0)
            .collect()
    }

    /// Clear every particle's touched flag.
    pub fn clear_touched(&mut self) {
        self.touched.fill(0);
    }

    /// [`World::touched`], then [`World::clear_touched`].
    pub fn take_touched(&mut self) -> Vec<bool> {
        let t = self.touched();
        self.clear_touched();
        t
    }

    /// Touching particle pairs at the last evaluation.
    pub fn touching_pairs(&self) -> usize {
        self.pflags.iter().filter(|&&f| f & 1 != 0).count()
    }

    /// Store every touching pair's force at each evaluation so that
    /// [`World::contacts`] can report it (default on; drivers switch it off
    /// between snapshots, which saves memory traffic in the pair pass).
    pub fn set_record_contacts(&mut self, on: bool) {
        self.record = on;
    }

    /// The [`World::set_record_contacts`] setting.
    pub fn records_contacts(&self) -> bool {
        self.record
    }

    /// Storage indices sorted by id.
    pub(super) fn by_id(&self) -> Vec<usize> {
        let mut o: Vec<usize> = (0..self.len()).collect();
        o.sort_by_key(|&k| self.id[k]);
        o
    }

    /// All particles, ordered by id (in a periodic cell, positions wrapped into it).
    pub fn particles(&self) -> Vec<ParticleState> {
        let lengths = self.cell.as_ref().map(|c| c.lengths);
        self.by_id()
            .into_iter()
            .map(|k| ParticleState {
                id: self.id[k],
                position: match lengths {
                    None => self.x[k].to3(),
                    Some(l) => {
                        D::V::from_fn(|q| crate::domain::wrap_component(self.x[k].get(q), l[q]))
                            .to3()
                    }
                },
                velocity: self.vel(k).to3(),
                omega: self.spin(k).to3(),
                radius: self.r[k],
                species: self.species[k],
                tag: self.tag[k],
            })
            .collect()
    }

    /// Every touching contact (particle pairs ordered by (i, j) id, then walls).
    pub fn contacts(&self) -> Vec<ContactState> {
        let mut out = vec![];
        for i in 0..self.len() {
            for k in self.nl.start[i] as usize..self.nl.start.get(i + 1).map_or(0, |&s| s as usize)
            {
                let fl = self.pflags[k];
                if fl & 1 == 0 {
                    continue;
                }
                assert!(
                    self.rec_valid,
                    "contact forces were not recorded at the last evaluation (World::set_record_contacts)"
                );
                let j = self.nl.j[k] as usize;
                // orient so that i has the smaller id
                let (a, b, sign) = if self.id[i] < self.id[j] {
                    (i, j, 1.0)
                } else {
                    (j, i, -1.0)
                };
                let d = self.image(self.x[a] - self.x[b]);
                let dist = d.norm();
                let n = d * (1.0 / dist);
                let delta = self.r[a] + self.r[b] - dist;
                let force = self.rec_force[k] * sign;
                let fnm = force.dot(n);
                let ft = force - n * fnm;
                let point = self.x[a] - n * (self.r[a] - 0.5 * delta);
                out.push(ContactState {
                    i: self.id[a],
                    j: Some(self.id[b]),
                    wall: None,
                    point: point.to3(),
                    normal: n.to3(),
                    branch: (-d).to3(),
                    overlap: delta,
                    fn_mag: fnm,
                    ft: ft.to3(),
                    sliding: fl & 2 != 0,
                });
            }
        }
        out.sort_by_key(|c| (c.i, c.j));
        let nw = self.walls.len();
        for k in self.by_id() {
            for wi in 0..nw {
                let s = &self.wall_slots[k * nw + wi];
                if s.flags & 1 == 0 {
                    continue;
                }
                if let Some(pr) = self.walls[wi].probe(self.x[k], self.r[k]) {
                    out.push(self.wall_contact_state(
                        k,
                        wi as u32,
                        pr.normal,
                        pr.delta,
                        s.force,
                        s.flags & 2 != 0,
                    ));
                }
            }
            for c in self.feat.get(k).into_iter().flatten() {
                out.push(self.wall_contact_state(k, c.wall, c.normal, c.delta, c.force, c.sliding));
            }
        }
        out
    }

    /// A wall contact of particle `k` as it leaves the engine (the point
    /// midway through the overlap, as the force law sees it).
    fn wall_contact_state(
        &self,
        k: usize,
        wall: u32,
        normal: D::V,
        delta: f64,
        force: D::V,
        sliding: bool,
    ) -> ContactState {
        let fnm = force.dot(normal);
        let ft = force - normal * fnm;
        let a = self.r[k] - 0.5 * delta;
        ContactState {
            i: self.id[k],
            j: None,
            wall: Some(wall),
            point: (self.x[k] - normal * a).to3(),
            normal: normal.to3(),
            branch: (normal * (-2.0 * a)).to3(),
            overlap: delta,
            fn_mag: fnm,
            ft: ft.to3(),
            sliding,
        }
    }

    /// Translational + rotational kinetic energy (fixed-order sum).
    pub fn kinetic_energy(&self) -> f64 {
        fixed_sum(self.len(), 0.0, |k| {
            0.5 * self.vel(k).norm2() / self.inv_m[k] + 0.5 * self.spin(k).norm2() / self.inv_i[k]
        })
    }

    /// Translational kinetic energy only.
    pub fn translational_energy(&self) -> f64 {
        fixed_sum(self.len(), 0.0, |k| {
            0.5 * self.vel(k).norm2() / self.inv_m[k]
        })
    }

    /// Largest particle speed.
    pub fn max_speed(&self) -> f64 {
        (0..self.len())
            .map(|k| self.vel(k).norm())
            .fold(0.0, f64::max)
    }

    /// Elastic energy stored in the normal springs of touching pairs, for the
    /// linear law ½ kn δ² (Hertz: 2/5 kn(δ) δ², the integral of the Hertz force).
    /// Tangential springs add ½ kt |ξ|² (linear law).
    pub fn elastic_energy(&self) -> f64 {
        let mut e = 0.0;
        let hertz = self.cfg.contact.law == LawKind::HertzMindlin;
        for i in 0..self.len() {
            for k in self.nl.start[i] as usize..self.nl.start.get(i + 1).map_or(0, |&s| s as usize)
            {
                let j = self.nl.j[k] as usize;
                let delta = self.r[i] + self.r[j] - self.image(self.x[i] - self.x[j]).norm();
                if delta <= 0.0 {
                    continue;
                }
                let p = self
                    .table
                    .get(self.species[i] as usize, self.species[j] as usize);
                if hertz {
                    let rs = self.r[i] * self.r[j] / (self.r[i] + self.r[j]);
                    e += 0.4 * p.kn * (rs * delta).sqrt() * delta * delta;
                } else {
                    e += 0.5 * p.kn * delta * delta + 0.5 * p.kt * self.hist[k].norm2();
                }
            }
        }
        let nw = self.walls.len();
        for k in 0..self.len() {
            for wi in 0..nw {
                if self.walls[wi].multi_contact() {
                    continue;
                }
                if let Some(pr) = self.walls[wi].probe(self.x[k], self.r[k]) {
                    let p = self
                        .table
                        .get(self.species[k] as usize, self.wall_species[wi] as usize);
                    let hist = self.wall_slots[k * nw + wi].hist;
                    if hertz {
                        e += 0.4 * p.kn * (self.r[k] * pr.delta).sqrt() * pr.delta * pr.delta;
                    } else {
                        e += 0.5 * p.kn * pr.delta * pr.delta + 0.5 * p.kt * hist.norm2();
                    }
                }
            }
            for c in self.feat.get(k).into_iter().flatten() {
                let p = self.table.get(
                    self.species[k] as usize,
                    self.wall_species[c.wall as usize] as usize,
                );
                if hertz {
                    e += 0.4 * p.kn * (self.r[k] * c.delta).sqrt() * c.delta * c.delta;
                } else {
                    e += 0.5 * p.kn * c.delta * c.delta + 0.5 * p.kt * c.hist.norm2();
                }
            }
        }
        e
    }

    /// Total linear momentum.
    pub fn momentum(&self) -> D::V {
        fixed_sum(self.len(), D::V::zero(), |k| {
            self.vel(k) * (1.0 / self.inv_m[k])
        })
    }

    /// Total angular momentum about the origin (orbital + spin).
    pub fn angular_momentum(&self) -> D::A {
        fixed_sum(self.len(), D::A::zero(), |k| {
            D::cross_vv(self.x[k], self.vel(k) * (1.0 / self.inv_m[k]))
                + self.spin(k) * (1.0 / self.inv_i[k])
        })
    }

    /// Bytes of the state (id, x, v, ω per particle, in id order; little endian):
    /// what `state_hash` hashes.
    pub fn state_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(self.len() * 80);
        for k in self.by_id() {
            b.extend_from_slice(&self.id[k].to_le_bytes());
            for c in self.x[k]
                .to3()
                .into_iter()
                .chain(self.vel(k).to3())
                .chain(self.spin(k).to3())
            {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b
    }
}
