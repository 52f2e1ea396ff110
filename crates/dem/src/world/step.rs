//! One velocity-Verlet step: drift, list rebuild when needed, force
//! evaluation, and the blow-up checks.

use super::World;
use crate::contact::LawKind;
use crate::error::DemError;
use crate::math::{Dim, Vector};
use crate::neighbor::CHUNK;
use rayon::prelude::*;

impl<D: Dim> World<D> {
    /// Build the neighbour list and the forces of the current state if needed
    /// (called by [`World::step`]; call it before reading contacts at t = 0).
    pub fn prepare(&mut self) -> Result<(), DemError> {
        if self.need_rebuild {
            self.flush_kick();
            self.rebuild();
            self.compute_forces()?;
        }
        Ok(())
    }

    /// Advance one time step: move the walls ([`crate::Wall::advance`]) from
    /// the current time, then integrate the particles.
    pub fn step(&mut self) -> Result<(), DemError> {
        self.advance_walls();
        self.prepare()?;
        let dt = self.cfg.dt;
        let half = 0.5 * dt;
        let g = self.cfg.gravity;
        let skin_half2 = 0.25 * self.skin * self.skin;
        // 1. (the previous step's pending second half kick, then) half kick + drift
        let pending = self.kick_pending;
        self.kick_pending = false;
        let (x, v, w, f, t) = (&mut self.x, &mut self.v, &mut self.w, &self.f, &self.t);
        let (inv_m, inv_i, x_ref) = (&self.inv_m, &self.inv_i, &self.x_ref);
        let (moved, bad): (f64, Option<usize>) = x
            .par_chunks_mut(CHUNK)
            .zip(v.par_chunks_mut(CHUNK))
            .zip(w.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((xc, vc), wc))| {
                let base = c * CHUNK;
                let mut worst = 0.0f64;
                let mut bad = None;
                for o in 0..xc.len() {
                    let k = base + o;
                    if pending {
                        vc[o] += (f[k] * inv_m[k] + g) * half;
                        wc[o] += t[k] * (inv_i[k] * half);
                    }
                    vc[o] += (f[k] * inv_m[k] + g) * half;
                    wc[o] += t[k] * (inv_i[k] * half);
                    xc[o] += vc[o] * dt;
                    let d2 = (xc[o] - x_ref[k]).norm2();
                    if !d2.is_finite() {
                        bad.get_or_insert(k);
                    } else if d2 > worst {
                        worst = d2;
                    }
                }
                (worst, bad)
            })
            .reduce(|| (0.0, None), |a, b| (a.0.max(b.0), a.1.or(b.1)));
        self.time += dt;
        self.step += 1;
        if let Some(k) = bad {
            return Err(self.blow_up(k, "position or velocity is not finite".into()));
        }
        if moved > skin_half2 {
            self.rebuild();
        }
        self.compute_forces()?;
        // 4. second half kick: deferred to the next drift pass (see `kick_pending`)
        self.kick_pending = true;
        Ok(())
    }

    pub(super) fn blow_up(&self, k: usize, what: String) -> DemError {
        DemError::BlowUp {
            step: self.step,
            time: self.time,
            particle: self.id.get(k).copied().unwrap_or(0),
            what,
            suggested_dt: self.cfg.dt.min(0.1 * self.critical_dt()) * 0.5,
        }
    }

    /// Pair kernel plus gather and walls: fills `f` and `t`.
    pub(super) fn compute_forces(&mut self) -> Result<(), DemError> {
        match self.cfg.contact.law {
            LawKind::Linear => self.compute_forces_law::<false>(),
            LawKind::HertzMindlin => self.compute_forces_law::<true>(),
        }
    }

    fn compute_forces_law<const HERTZ: bool>(&mut self) -> Result<(), DemError> {
        let (pair_bad, wall_bad) = self.pair_forces::<HERTZ>();
        if let Some((i, frac)) = pair_bad {
            return Err(self.blow_up(
                i,
                format!("overlap of {:.1} % of the smaller radius", 100.0 * frac),
            ));
        }
        if let Some((p, frac)) = wall_bad {
            return Err(self.blow_up(
                p,
                format!("wall overlap of {:.1} % of the radius", 100.0 * frac),
            ));
        }
        Ok(())
    }
}
