//! What leaves the engine: particles and contacts in id order, contact
//! counts, energies and momenta (fixed-order sums), and the state bytes that
//! `state_hash` hashes.

use super::World;
use crate::contact::LawKind;
use crate::math::{Dim, Vector};
use crate::neighbor::CHUNK;
use crate::shape::{ContactPoints, segment_contacts};
use rayon::prelude::*;

/// One particle in an output frame (ordered by id), padded to 3D.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ParticleState {
    pub id: u64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub omega: [f64; 3],
    /// Radius (elongated shapes: the bounding radius).
    pub radius: f64,
    pub species: u32,
    pub tag: u32,
    /// Orientation angle about z (rad; 0 in 3D).
    pub angle: f64,
    pub shape: crate::shape::Shape,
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
    /// How many of the two bodies are elongated (0: disk–disk or a round
    /// particle on a wall, 1: disk–rcr or an rcr on a wall, 2: rcr–rcr):
    /// the contact type of the partial tensors.
    pub elongated: u8,
    /// The second point of a two-point (side–side, or both ends on a wall)
    /// contact.
    pub second: bool,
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
                // (a two-point contact counts once per point)
                let points = (self.pflags[k] & 1) as u32 + ((self.pflags[k] >> 2) & 1) as u32;
                c[i] += points;
                c[self.nl.j[k] as usize] += points;
            }
        }
        let nw = self.walls.len();
        for (q, s) in self.wall_slots.iter().enumerate() {
            c[q / nw.max(1)] += (s.flags & 1) as u32;
        }
        for (q, s) in self.wall_slots2.iter().enumerate() {
            c[q / nw.max(1)] += (s.flags & 1) as u32;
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
        self.pflags.iter().filter(|&&f| f & 5 != 0).count()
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
                angle: D::orient_angle(self.orient[k]),
                shape: self.shape_at(k),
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
                if fl & 5 == 0 {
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
                if self.shaped() && (self.half[i] > 0.0 || self.half[j] > 0.0) {
                    let elongated = (self.half[i] > 0.0) as u8 + (self.half[j] > 0.0) as u8;
                    let cps = self.pair_points(i, j);
                    let forces = [self.rec_force[k], self.rec_force2[k]];
                    for (q, cp) in cps.points.iter().enumerate() {
                        let Some(c) = cp else { continue };
                        if fl & (1 << (2 * q)) == 0 {
                            continue;
                        }
                        let force = forces[q] * sign;
                        let n = c.normal * sign;
                        let fnm = force.dot(n);
                        out.push(ContactState {
                            i: self.id[a],
                            j: Some(self.id[b]),
                            wall: None,
                            point: c.point.to3(),
                            normal: n.to3(),
                            branch: (self.x[b] - self.x[a]).to3(),
                            overlap: c.delta,
                            fn_mag: fnm,
                            ft: (force - n * fnm).to3(),
                            sliding: fl & (2 << (2 * q)) != 0,
                            elongated,
                            second: q == 1,
                        });
                    }
                    continue;
                }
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
                    elongated: 0,
                    second: false,
                });
            }
        }
        out.sort_by_key(|c| (c.i, c.j, c.second));
        let nw = self.walls.len();
        for k in self.by_id() {
            for wi in 0..nw {
                let s = &self.wall_slots[k * nw + wi];
                if self.shaped() && self.half[k] > 0.0 {
                    let s2 = &self.wall_slots2[k * nw + wi];
                    out.extend(self.end_contact_states(k, wi, [s, s2]));
                    continue;
                }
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
            elongated: 0,
            second: false,
        }
    }

    /// The contact points of storage indices i and j (a shaped world's
    /// pair), as the pair pass found them.
    pub(super) fn pair_points(&self, i: usize, j: usize) -> ContactPoints<D::V> {
        segment_contacts::<D>(&self.body(i), &self.body(j), self.id[i] < self.id[j])
    }

    /// The touching end contacts of elongated particle `k` with analytic
    /// wall `wi` (the − end's slot first).
    fn end_contact_states(
        &self,
        k: usize,
        wi: usize,
        slots: [&super::WallSlot<D>; 2],
    ) -> Vec<ContactState> {
        let axis = D::body_axis(self.orient[k]);
        let (cap, half) = (self.cap[k], self.half[k]);
        let mut out = vec![];
        let mut second = false;
        for (slot, s) in slots.into_iter().zip([-half, half]) {
            if slot.flags & 1 == 0 {
                continue;
            }
            let Some(pr) = self.walls[wi].probe(self.x[k] + axis * s, cap) else {
                continue;
            };
            let lever = axis * s - pr.normal * (cap - 0.5 * pr.delta);
            let fnm = slot.force.dot(pr.normal);
            out.push(ContactState {
                i: self.id[k],
                j: None,
                wall: Some(wi as u32),
                point: (self.x[k] + lever).to3(),
                normal: pr.normal.to3(),
                branch: (lever * 2.0).to3(),
                overlap: pr.delta,
                fn_mag: fnm,
                ft: (slot.force - pr.normal * fnm).to3(),
                sliding: slot.flags & 2 != 0,
                elongated: 1,
                second,
            });
            second = true;
        }
        out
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
                let p = self
                    .table
                    .get(self.species[i] as usize, self.species[j] as usize);
                if self.shaped() && (self.half[i] > 0.0 || self.half[j] > 0.0) {
                    let rs = self.cap[i] * self.cap[j] / (self.cap[i] + self.cap[j]);
                    let cps = self.pair_points(i, j);
                    for (c, h) in cps.points.iter().zip([self.hist[k], self.hist2[k]]) {
                        if let Some(c) = c {
                            e += if hertz {
                                0.4 * p.kn * (rs * c.delta).sqrt() * c.delta * c.delta
                            } else {
                                0.5 * p.kn * c.delta * c.delta + 0.5 * p.kt * h.norm2()
                            };
                        }
                    }
                    continue;
                }
                let delta = self.r[i] + self.r[j] - self.image(self.x[i] - self.x[j]).norm();
                if delta <= 0.0 {
                    continue;
                }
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
                if self.shaped() && self.half[k] > 0.0 {
                    let p = self
                        .table
                        .get(self.species[k] as usize, self.wall_species[wi] as usize);
                    let axis = D::body_axis(self.orient[k]);
                    let (cap, half) = (self.cap[k], self.half[k]);
                    let slots = [
                        &self.wall_slots[k * nw + wi],
                        &self.wall_slots2[k * nw + wi],
                    ];
                    for (slot, s) in slots.into_iter().zip([-half, half]) {
                        if let Some(pr) = self.walls[wi].probe(self.x[k] + axis * s, cap) {
                            e += if hertz {
                                0.4 * p.kn * (cap * pr.delta).sqrt() * pr.delta * pr.delta
                            } else {
                                0.5 * p.kn * pr.delta * pr.delta + 0.5 * p.kt * slot.hist.norm2()
                            };
                        }
                    }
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

    /// Force and torque on every particle at the last evaluation, in id
    /// order (contacts only: gravity is not in them).
    pub fn loads(&self) -> Vec<([f64; 3], [f64; 3])> {
        self.by_id()
            .into_iter()
            .map(|k| (self.f[k].to3(), self.t[k].to3()))
            .collect()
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

    /// Bytes of the state (id, x, v, ω per particle, and the orientation's
    /// numbers where the dimension has one, in id order; little endian): what
    /// `state_hash` hashes.
    pub fn state_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(self.len() * 88);
        let mut dofs = Vec::with_capacity(D::ORIENT_DOFS);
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
            dofs.clear();
            D::orient_dofs(self.orient[k], &mut dofs);
            for c in &dofs {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b
    }
}
