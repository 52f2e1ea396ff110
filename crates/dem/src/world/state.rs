//! The world's complete dynamic state as checkpoint bytes (see
//! [`crate::checkpoint`]): saved without touching anything (the pending half
//! kick stays pending), restored into a world built from the same setup.

use super::{BlockPlan, CellState, FeatureContact, PairEnergy, WallSlot, World};
use crate::checkpoint::{CheckpointError, Decoder, Encoder};
use crate::domain::{CellControl, EnergyLedger};
use crate::math::Dim;
use crate::neighbor::VerletList;

const MAGIC: &str = "repro-world";

impl<D: Dim> World<D> {
    /// Every bit of state the next step reads. Scratch that the next force
    /// evaluation rebuilds (the block plan of the pair pass, which depends on
    /// the thread count but never changes results, and the recorded pair
    /// forces) is left out.
    pub fn save_state(&self) -> Vec<u8> {
        let mut e = Encoder::new();
        e.magic(MAGIC);
        e.u32(D::D as u32);
        e.u64(self.len() as u64);
        e.u64(self.walls.len() as u64);
        e.f64(self.cfg.dt);
        e.vector(self.cfg.gravity);
        e.f64(self.skin);
        e.f64(self.time);
        e.u64(self.step);
        e.u64(self.rebuilds);
        e.bool(self.need_rebuild);
        e.bool(self.kick_pending);
        e.bool(self.record);
        e.u64s(&self.id);
        e.vectors(&self.x);
        e.vectors(&self.v);
        e.vectors(&self.w);
        e.vectors(&self.f);
        e.vectors(&self.t);
        e.f64s(&self.r);
        e.f64s(&self.inv_m);
        e.f64s(&self.inv_i);
        e.u32s(&self.species);
        e.u32s(&self.tag);
        e.u8s(&self.touched);
        e.vectors(&self.x_ref);
        e.u32s(&self.nl.start);
        e.u32s(&self.nl.j);
        e.vectors(&self.hist);
        e.u8s(&self.pflags);
        e.u64(self.wall_slots.len() as u64);
        for s in &self.wall_slots {
            e.vector(s.hist);
            e.vector(s.force);
            e.u8(s.flags);
        }
        e.u8s(&self.wall_touch);
        e.u64(self.wall_cand.len() as u64);
        for c in &self.wall_cand {
            e.u32s(c);
        }
        // meshes: per particle its candidates and feature contacts (worlds
        // without a multi-contact wall write nothing here)
        if self.has_multi_contact_walls() {
            for k in 0..self.len() {
                let cand = self.feat_cand.get(k).map_or(&[][..], |c| &c[..]);
                e.u64(cand.len() as u64);
                for &(w, f, dist) in cand {
                    e.u32(w);
                    e.u32(f);
                    e.f64(dist);
                }
                let fc = self.feat.get(k).map_or(&[][..], |c| &c[..]);
                e.u64(fc.len() as u64);
                for c in fc {
                    e.u32(c.wall);
                    e.u64(c.feature);
                    e.vector(c.hist);
                    e.vector(c.force);
                    e.vector(c.normal);
                    e.f64(c.delta);
                    e.bool(c.sliding);
                }
            }
        }
        for w in &self.walls {
            e.str(w.kind());
            w.save_state(&mut e);
        }
        e.bool(self.cell.is_some());
        if let Some(c) = &self.cell {
            save_cell(&mut e, c);
        }
        // orientations (2D), then the shapes and second contact points of
        // a shaped world
        if D::ORIENT_DOFS > 0 {
            let mut dofs = Vec::with_capacity(self.orient.len() * D::ORIENT_DOFS);
            for &o in &self.orient {
                D::orient_dofs(o, &mut dofs);
            }
            e.f64s(&dofs);
        }
        e.bool(self.shaped());
        if self.shaped() {
            e.f64s(&self.half);
            e.f64s(&self.cap);
            let mut dofs = Vec::with_capacity(self.orient_ref.len() * D::ORIENT_DOFS);
            for &o in &self.orient_ref {
                D::orient_dofs(o, &mut dofs);
            }
            e.f64s(&dofs);
            e.vectors(&self.hist2);
            e.u64(self.wall_slots2.len() as u64);
            for s in &self.wall_slots2 {
                e.vector(s.hist);
                e.vector(s.force);
                e.u8(s.flags);
            }
        }
        e.bytes
    }

    /// Put back what [`World::save_state`] wrote. The world must have been
    /// built from the same setup: the same walls (kinds and order), pair
    /// table and materials; its particles are replaced. Every length is
    /// checked against the others, so a foreign or damaged state is an
    /// error, not a misread run.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), CheckpointError> {
        let mismatch = |m: String| CheckpointError::Mismatch(m);
        let mut d = Decoder::new(bytes);
        d.magic(MAGIC)?;
        let dim = d.u32("the dimension")? as usize;
        if dim != D::D {
            return Err(mismatch(format!(
                "it holds a {dim}D world, this run is {}D",
                D::D
            )));
        }
        let n = d.u64("the particle count")? as usize;
        let nw = d.u64("the wall count")? as usize;
        if nw != self.walls.len() {
            return Err(mismatch(format!(
                "it has {nw} walls, this run {}",
                self.walls.len()
            )));
        }
        let dt = d.f64("dt")?;
        let gravity = d.vector("gravity")?;
        let skin = d.f64("skin")?;
        let time = d.f64("time")?;
        let step = d.u64("step")?;
        let rebuilds = d.u64("rebuilds")?;
        let need_rebuild = d.bool("flags")?;
        let kick_pending = d.bool("flags")?;
        let record = d.bool("flags")?;
        let id = d.u64s("ids")?;
        let x = d.vectors("positions")?;
        let v = d.vectors("velocities")?;
        let w = d.vectors("angular velocities")?;
        let f = d.vectors("forces")?;
        let t = d.vectors("torques")?;
        let r = d.f64s("radii")?;
        let inv_m = d.f64s("masses")?;
        let inv_i = d.f64s("inertias")?;
        let species = d.u32s("species")?;
        let tag = d.u32s("tags")?;
        let touched = d.u8s("touched flags")?;
        let x_ref = d.vectors("reference positions")?;
        let nl = VerletList {
            start: d.u32s("the Verlet list")?,
            j: d.u32s("the Verlet list")?,
        };
        let hist = d.vectors("tangential histories")?;
        let pflags = d.u8s("pair flags")?;
        let ns = d.u64("wall slots")? as usize;
        if ns != n * nw {
            return Err(mismatch(format!(
                "{ns} wall slots for {n} particles and {nw} walls"
            )));
        }
        let mut wall_slots = Vec::with_capacity(ns);
        for _ in 0..ns {
            wall_slots.push(WallSlot {
                hist: d.vector("wall slots")?,
                force: d.vector("wall slots")?,
                flags: d.u8("wall slots")?,
            });
        }
        let wall_touch = d.u8s("wall flags")?;
        let nc = d.u64("wall candidates")? as usize;
        if nc != nw && nc != 0 {
            return Err(mismatch(format!("{nc} candidate lists for {nw} walls")));
        }
        let mut wall_cand = Vec::with_capacity(nc);
        for _ in 0..nc {
            wall_cand.push(d.u32s("wall candidates")?);
        }
        let (mut feat, mut feat_cand) = (vec![], vec![]);
        if self.has_multi_contact_walls() {
            let count =
                |d: &mut Decoder<'_>, what: &'static str| -> Result<usize, CheckpointError> {
                    let c = d.u64(what)? as usize;
                    if c > 1 << 24 {
                        return Err(mismatch(format!("{c} {what} for one particle")));
                    }
                    Ok(c)
                };
            for _ in 0..n {
                let nc = count(&mut d, "mesh candidates")?;
                let mut cand = Vec::with_capacity(nc);
                for _ in 0..nc {
                    let w = d.u32("mesh candidates")?;
                    let f = d.u32("mesh candidates")?;
                    let dist = d.f64("mesh candidates")?;
                    if w as usize >= nw || !self.walls[w as usize].multi_contact() {
                        return Err(mismatch(format!(
                            "a mesh candidate of wall {w}, not a mesh"
                        )));
                    }
                    cand.push((w, f, dist));
                }
                feat_cand.push(cand);
                let nf = count(&mut d, "mesh contacts")?;
                let mut fc = Vec::with_capacity(nf);
                for _ in 0..nf {
                    let c = FeatureContact {
                        wall: d.u32("mesh contacts")?,
                        feature: d.u64("mesh contacts")?,
                        hist: d.vector("mesh contacts")?,
                        force: d.vector("mesh contacts")?,
                        normal: d.vector("mesh contacts")?,
                        delta: d.f64("mesh contacts")?,
                        sliding: d.bool("mesh contacts")?,
                    };
                    if c.wall as usize >= nw {
                        return Err(mismatch(format!("a mesh contact with wall {}", c.wall)));
                    }
                    fc.push(c);
                }
                feat.push(fc);
            }
        }
        let per_particle = [
            ("ids", id.len()),
            ("velocities", v.len()),
            ("angular velocities", w.len()),
            ("forces", f.len()),
            ("torques", t.len()),
            ("radii", r.len()),
            ("masses", inv_m.len()),
            ("inertias", inv_i.len()),
            ("species", species.len()),
            ("tags", tag.len()),
            ("touched flags", touched.len()),
            ("reference positions", x_ref.len()),
        ];
        if wall_touch.len() != n * nw {
            return Err(mismatch(format!(
                "{} wall flags for {n} particles and {nw} walls",
                wall_touch.len()
            )));
        }
        for (what, len) in per_particle {
            if len != n || x.len() != n {
                return Err(mismatch(format!("{len} {what} for {n} particles")));
            }
        }
        let pairs = nl.j.len();
        // a world saved before its first list build has no list yet
        let unbuilt = need_rebuild && nl.start.is_empty() && pairs == 0;
        if !unbuilt
            && (nl.start.len() != n + 1
                || hist.len() != pairs
                || pflags.len() != pairs
                || nl.start.last().is_some_and(|&s| s as usize != pairs)
                || nl.j.iter().any(|&j| j as usize >= n)
                || wall_cand.iter().flatten().any(|&k| k as usize >= n))
        {
            return Err(mismatch("the Verlet list is inconsistent".into()));
        }
        if let Some(&s) = species
            .iter()
            .find(|&&s| s as usize >= self.table.species())
        {
            return Err(mismatch(format!(
                "species {s} is not in this run's pair table"
            )));
        }
        // the walls last: same kinds in the same order, then their state; a
        // failure part-way puts back what was there
        let mut before = Encoder::new();
        for w in &self.walls {
            w.save_state(&mut before);
        }
        let mut walls = std::mem::take(&mut self.walls);
        let restored = (|| {
            for (k, wall) in walls.iter_mut().enumerate() {
                let kind = d.str("a wall kind")?;
                if kind != wall.kind() {
                    return Err(mismatch(format!(
                        "wall {k} is a {kind} there and a {} here",
                        wall.kind()
                    )));
                }
                wall.restore_state(&mut d)?;
            }
            Ok(())
        })();
        let restored = restored.and_then(|()| {
            let periodic = d.bool("the domain")?;
            if periodic != self.cell.is_some() {
                return Err(mismatch(format!(
                    "it holds {} world, this run {}",
                    if periodic { "a periodic" } else { "an open" },
                    if self.cell.is_some() {
                        "a periodic one"
                    } else {
                        "an open one"
                    }
                )));
            }
            let cell = if periodic {
                Some(restore_cell(&mut d)?)
            } else {
                None
            };
            let orient: Vec<D::Orient> = if D::ORIENT_DOFS > 0 {
                let a = d.f64s("orientations")?;
                if a.len() != n * D::ORIENT_DOFS {
                    return Err(mismatch(format!(
                        "{} orientation numbers for {n} particles (×{})",
                        a.len(),
                        D::ORIENT_DOFS
                    )));
                }
                a.chunks_exact(D::ORIENT_DOFS)
                    .map(D::orient_from_dofs)
                    .collect()
            } else {
                vec![D::Orient::default(); n]
            };
            let mut shapes = (vec![], vec![], vec![], vec![], vec![]);
            if d.bool("the shapes")? {
                let half = d.f64s("shapes")?;
                let cap = d.f64s("shapes")?;
                let oref = d.f64s("reference orientations")?;
                let hist2 = d.vectors("second contact points")?;
                let ns2 = d.u64("second wall slots")? as usize;
                if half.len() != n
                    || cap.len() != n
                    || oref.len() != n * D::ORIENT_DOFS
                    || hist2.len() != pairs
                    || ns2 != n * nw
                {
                    return Err(mismatch("the shapes are inconsistent".into()));
                }
                let oref: Vec<D::Orient> = if D::ORIENT_DOFS > 0 {
                    oref.chunks_exact(D::ORIENT_DOFS)
                        .map(D::orient_from_dofs)
                        .collect()
                } else {
                    vec![D::Orient::default(); n]
                };
                let mut slots2 = Vec::with_capacity(ns2);
                for _ in 0..ns2 {
                    slots2.push(WallSlot {
                        hist: d.vector("second wall slots")?,
                        force: d.vector("second wall slots")?,
                        flags: d.u8("second wall slots")?,
                    });
                }
                shapes = (half, cap, oref, hist2, slots2);
            }
            d.finish("the world")?;
            Ok((cell, orient, shapes))
        });
        if restored.is_err() {
            let mut back = Decoder::new(&before.bytes);
            for w in walls.iter_mut() {
                w.restore_state(&mut back)
                    .expect("a wall reads back its own state");
            }
        }
        self.walls = walls;
        let (cell, orient, (half, cap, orient_ref, hist2, wall_slots2)) = restored?;
        self.orient = orient;
        self.half = half;
        self.cap = cap;
        self.orient_ref = orient_ref;
        self.hist2 = hist2;
        self.wall_slots2 = wall_slots2;
        self.rec_force2 = vec![];
        self.cfg.dt = dt;
        self.cfg.gravity = gravity;
        self.skin = skin;
        self.time = time;
        self.step = step;
        self.rebuilds = rebuilds;
        self.need_rebuild = need_rebuild;
        self.kick_pending = kick_pending;
        self.record = record;
        self.id = id;
        self.x = x;
        self.v = v;
        self.w = w;
        self.f = f;
        self.t = t;
        self.r = r;
        self.inv_m = inv_m;
        self.inv_i = inv_i;
        self.species = species;
        self.note_species();
        self.tag = tag;
        self.touched = touched;
        self.x_ref = x_ref;
        self.rec_force = vec![];
        self.rec_valid = false;
        self.nl = nl;
        self.hist = hist;
        self.pflags = pflags;
        self.remote_force = vec![];
        self.plan = BlockPlan::default();
        self.wall_slots = wall_slots;
        self.wall_touch = wall_touch;
        self.wall_cand = wall_cand;
        self.feat = feat;
        self.feat_cand = feat_cand;
        self.pair_energy = if cell.is_some() {
            vec![PairEnergy::default(); pairs]
        } else {
            vec![]
        };
        self.cell = cell;
        Ok(())
    }
}

fn save_cell(e: &mut Encoder, c: &CellState) {
    for v in [
        c.lengths,
        c.ref_lengths,
        c.grad,
        c.ledger.virial,
        c.ledger.stiffness,
    ] {
        for x in v {
            e.f64(x);
        }
    }
    save_control(e, &c.control);
    e.f64(c.integral);
    e.f64(c.cutoff);
    e.f64(c.ledger.work);
    e.f64(c.ledger.friction);
    e.f64(c.ledger.damping);
    e.bool(c.have_virial);
    e.f64(c.mass);
}

fn restore_cell(d: &mut Decoder) -> Result<CellState, CheckpointError> {
    let three = |d: &mut Decoder| -> Result<[f64; 3], CheckpointError> {
        Ok([d.f64("the cell")?, d.f64("the cell")?, d.f64("the cell")?])
    };
    let lengths = three(d)?;
    let ref_lengths = three(d)?;
    let grad = three(d)?;
    let virial = three(d)?;
    let stiffness = three(d)?;
    let control = restore_control(d)?;
    let mut c = CellState::new(lengths, control);
    c.ref_lengths = ref_lengths;
    c.grad = grad;
    c.integral = d.f64("the cell")?;
    c.cutoff = d.f64("the cell")?;
    c.ledger = EnergyLedger {
        work: d.f64("the ledger")?,
        friction: d.f64("the ledger")?,
        damping: d.f64("the ledger")?,
        virial,
        stiffness,
    };
    c.have_virial = d.bool("the ledger")?;
    c.mass = d.f64("the cell")?;
    Ok(c)
}

fn save_control(e: &mut Encoder, c: &CellControl) {
    match *c {
        CellControl::Rate(r) => {
            e.u8(0);
            r.iter().for_each(|&x| e.f64(x));
        }
        CellControl::Isotropic {
            p0,
            max_rate,
            response,
        } => {
            e.u8(1);
            [p0, max_rate, response].iter().for_each(|&x| e.f64(x));
        }
        CellControl::ConstantMean {
            axis,
            rate,
            p0,
            response,
            integral,
        } => {
            e.u8(2);
            e.u64(axis as u64);
            [rate, p0, response, integral]
                .iter()
                .for_each(|&x| e.f64(x));
        }
        CellControl::ConstantLateral {
            axis,
            rate,
            sigma,
            response,
            integral,
        } => {
            e.u8(3);
            e.u64(axis as u64);
            [rate, sigma, response, integral]
                .iter()
                .for_each(|&x| e.f64(x));
        }
    }
}

fn restore_control(d: &mut Decoder) -> Result<CellControl, CheckpointError> {
    let w = "the cell control";
    Ok(match d.u8(w)? {
        0 => CellControl::Rate([d.f64(w)?, d.f64(w)?, d.f64(w)?]),
        1 => CellControl::Isotropic {
            p0: d.f64(w)?,
            max_rate: d.f64(w)?,
            response: d.f64(w)?,
        },
        k @ (2 | 3) => {
            let axis = d.u64(w)? as usize;
            let (rate, target, response, integral) = (d.f64(w)?, d.f64(w)?, d.f64(w)?, d.f64(w)?);
            if k == 2 {
                CellControl::ConstantMean {
                    axis,
                    rate,
                    p0: target,
                    response,
                    integral,
                }
            } else {
                CellControl::ConstantLateral {
                    axis,
                    rate,
                    sigma: target,
                    response,
                    integral,
                }
            }
        }
        k => {
            return Err(CheckpointError::Mismatch(format!(
                "unknown cell control {k}"
            )));
        }
    })
}
