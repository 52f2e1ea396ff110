//! One velocity-Verlet step: drift, list rebuild when needed, force
//! evaluation, and the blow-up checks.

use super::World;
use super::drift::{Drift, drift_chunk_with};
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
            self.check_cell()?;
            if let Some(c) = &self.cell {
                c.control.validate(D::D)?;
            }
            self.flush_kick();
            self.rebuild();
            // at the start: the forces of the initial state. Mid-run
            // (particles or a mesh added since the last step) the last
            // evaluation's forces still hold for what was there, and a
            // newcomer's come with the next step's: evaluating here would
            // give every spring in contact a second increment v_t Δt
            if self.steps() == 0 {
                self.compute_forces(false)?;
            }
        }
        Ok(())
    }

    /// Advance one time step: move the walls ([`crate::Wall::advance`]) from
    /// the current time, then integrate the particles.
    pub fn step(&mut self) -> Result<(), DemError> {
        self.advance_walls();
        self.prepare()?;
        // a wall whose geometry moved skin/2 since its candidates were found
        // (a rotating mesh) needs them anew, with the particles' skin/2 budget
        // reset too: one full rebuild
        for (m, w) in self.wall_moved.iter_mut().zip(&self.walls) {
            *m = w.moved_since_mark();
        }
        let walls_moved = self.wall_moved.iter().any(|&m| m > 0.5 * self.skin);
        let dt = self.cfg.dt;
        let g = self.cfg.gravity;
        let mut skin_half2 = 0.25 * self.skin * self.skin;
        // periodic cell: deform it (affine drift below), and the list stays
        // valid while 2 max|u| + e·cutoff < skin (see `crate::domain`)
        let mut scale = [1.0; 3];
        let mut grad = [0.0; 3];
        if let Some(c) = self.cell.as_mut() {
            let mut stretch = 0.0f64;
            for k in 0..D::D {
                c.lengths[k] *= 1.0 + c.grad[k] * dt;
                scale[k] = c.lengths[k] / c.ref_lengths[k];
                stretch = stretch.max((scale[k] - 1.0).abs());
            }
            c.update_inverse();
            let room = 0.5 * (self.skin - stretch * c.cutoff);
            skin_half2 = if room > 0.0 { room * room } else { -1.0 };
            grad = c.grad;
        }
        let affine = self.cell.is_some();
        let drift = Drift::new(dt, D::D, g.to3(), grad, scale);
        // 1. (the previous step's pending second half kick, then) half kick + drift
        let pending = self.kick_pending;
        self.kick_pending = false;
        let (x, v, w, f, t) = (&mut self.x, &mut self.v, &mut self.w, &self.f, &self.t);
        let (inv_m, inv_i, x_ref) = (&self.inv_m, &self.inv_i, &self.x_ref);
        let drift = &drift;
        let (moved, bad): (f64, Option<usize>) = x
            .par_chunks_mut(CHUNK)
            .zip(v.par_chunks_mut(CHUNK))
            .zip(w.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((xc, vc), wc))| {
                let r = c * CHUNK..c * CHUNK + xc.len();
                let (fc, tc, xrc) = (&f[r.clone()], &t[r.clone()], &x_ref[r.clone()]);
                let (imc, iic) = (&inv_m[r.clone()], &inv_i[r.clone()]);
                // the loop compiled for AVX2 where the CPU has it (same bits)
                let (worst, bad) = crate::isa::best(
                    #[inline(always)]
                    || drift_chunk_with(pending, affine, drift, xc, vc, wc, fc, tc, imc, iic, xrc),
                );
                (worst, bad.map(|o| r.start + o))
            })
            .reduce(|| (0.0, None), |a, b| (a.0.max(b.0), a.1.or(b.1)));
        // the orientation turns with the half-kicked ω, as x moves with v;
        // in the same pass, an elongated particle's points have moved by up
        // to |Δx| + h |Δaxis| since the list build (its tips swing round as
        // it turns): the list holds its pairs while that stays below skin/2
        let mut swept = 0.0f64;
        if std::mem::size_of::<D::Orient>() > 0 {
            let sweep = self.shaped() && !affine;
            let (w, x, x_ref, half) = (&self.w, &self.x, &self.x_ref, &self.half);
            let orient_ref = &self.orient_ref;
            swept = self
                .orient
                .par_chunks_mut(CHUNK)
                .zip(w.par_chunks(CHUNK))
                .enumerate()
                .map(|(c, (oc, wc))| {
                    let mut worst = 0.0f64;
                    // compiled for AVX2 where the CPU has it (same bits)
                    crate::isa::best(
                        #[inline(always)]
                        || {
                            for (o, (ok, &wk)) in oc.iter_mut().zip(wc).enumerate() {
                                *ok = D::turn(*ok, wk, dt);
                                let k = c * CHUNK + o;
                                if sweep && half[k] > 0.0 {
                                    let turn = D::body_axis(*ok) - D::body_axis(orient_ref[k]);
                                    let d = (x[k] - x_ref[k]).norm2().sqrt()
                                        + half[k] * turn.norm2().sqrt();
                                    worst = worst.max(d * d);
                                }
                            }
                        },
                    );
                    worst
                })
                .reduce(|| 0.0, f64::max);
        }
        let moved = moved.max(swept);
        self.time += dt;
        self.step += 1;
        if let Some(k) = bad {
            return Err(self.blow_up(k, "position or velocity is not finite".into()));
        }
        if moved > skin_half2 || walls_moved {
            if self.cell.is_some() {
                self.check_cell()?;
            }
            self.rebuild();
        }
        self.compute_forces(true)?;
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

    /// Pair kernel plus gather and walls: fills `f` and `t`; in a periodic
    /// world also the ledger (with the step's work when `stepped`) and the
    /// next step's cell deformation.
    pub(super) fn compute_forces(&mut self, stepped: bool) -> Result<(), DemError> {
        let periodic = self.cell.is_some();
        // (shaped particles are refused in a periodic cell)
        match (self.cfg.contact.law, periodic, self.shaped()) {
            (LawKind::Linear, false, false) => self.compute_forces_law::<false, false, false>()?,
            (LawKind::HertzMindlin, false, false) => {
                self.compute_forces_law::<true, false, false>()?
            }
            (LawKind::Linear, true, _) => self.compute_forces_law::<false, true, false>()?,
            (LawKind::HertzMindlin, true, _) => self.compute_forces_law::<true, true, false>()?,
            (LawKind::Linear, false, true) => self.compute_forces_law::<false, false, true>()?,
            (LawKind::HertzMindlin, false, true) => {
                self.compute_forces_law::<true, false, true>()?
            }
        }
        self.load_walls();
        self.settle_ledger(stepped)
    }

    fn compute_forces_law<const HERTZ: bool, const PERIODIC: bool, const SHAPED: bool>(
        &mut self,
    ) -> Result<(), DemError> {
        let (pair_bad, wall_bad) = self.pair_forces::<HERTZ, PERIODIC, SHAPED>();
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
