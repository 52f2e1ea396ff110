//! The periodic cell inside the world (see [`crate::domain`]): its state,
//! the minimum image, the ledger update after each force evaluation and the
//! controller that sets the next step's velocity gradient.

use super::World;
use crate::domain::{
    CellControl, CellReading, Domain, EnergyLedger, image_component, wrap_component,
};
use crate::error::DemError;
use crate::math::{Dim, Vector};
use crate::neighbor::CHUNK;
use rayon::prelude::*;

/// A periodic world's cell.
#[derive(Clone, Debug)]
pub(crate) struct CellState {
    pub lengths: [f64; 3],
    pub inv: [f64; 3],
    /// Lengths at the last neighbour-list build.
    pub ref_lengths: [f64; 3],
    /// Velocity gradient diag(L̇/L) of the next step (= −strain rate).
    pub grad: [f64; 3],
    pub control: CellControl,
    /// The controller's integral state.
    pub integral: f64,
    /// 2 r_max + skin at the last list build.
    pub cutoff: f64,
    pub ledger: EnergyLedger,
    /// `ledger.virial` holds an evaluation after a step (for the trapezoid).
    pub have_virial: bool,
    /// Total mass (for the wave-transit time), set at every list build.
    pub mass: f64,
}

/// One pair's share of the ledger at one evaluation.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct PairEnergy<D: Dim> {
    pub friction: f64,
    pub damping: f64,
    /// ℓ_k F_k per axis.
    pub virial: D::V,
    /// k ℓ_k⁴/ℓ² per axis.
    pub stiffness: D::V,
}

impl CellState {
    pub fn new(lengths: [f64; 3], control: CellControl) -> Self {
        let mut c = CellState {
            lengths,
            inv: [0.0; 3],
            ref_lengths: lengths,
            grad: [0.0; 3],
            control,
            integral: 0.0,
            cutoff: 0.0,
            ledger: EnergyLedger::default(),
            have_virial: false,
            mass: 0.0,
        };
        c.update_inverse();
        c
    }

    pub fn update_inverse(&mut self) {
        for k in 0..3 {
            self.inv[k] = if self.lengths[k] > 0.0 {
                1.0 / self.lengths[k]
            } else {
                0.0
            };
        }
    }

    /// Minimum image of a separation.
    #[inline(always)]
    pub fn image<D: Dim>(&self, d: D::V) -> D::V {
        D::V::from_fn(|k| image_component(d.get(k), self.lengths[k], self.inv[k]))
    }

    /// G·d.
    #[inline(always)]
    pub fn affine<D: Dim>(&self, d: D::V) -> D::V {
        D::V::from_fn(|k| self.grad[k] * d.get(k))
    }

    pub fn volume<D: Dim>(&self) -> f64 {
        self.lengths[..D::D].iter().product()
    }
}

impl<D: Dim> World<D> {
    pub(super) fn cell_from_config(&self) -> Option<CellState> {
        match self.cfg.domain {
            Domain::Open => None,
            Domain::Periodic(c) => Some(CellState::new(c.lengths, c.control)),
        }
    }

    /// Side lengths of the periodic cell (`None`: open space).
    pub fn cell_lengths(&self) -> Option<[f64; 3]> {
        self.cell.as_ref().map(|c| c.lengths)
    }

    /// Volume (2D: area) of the periodic cell.
    pub fn cell_volume(&self) -> Option<f64> {
        self.cell.as_ref().map(|c| c.volume::<D>())
    }

    /// The strain rates (compression positive, 1/s) of the next step.
    pub fn cell_strain_rates(&self) -> Option<[f64; 3]> {
        self.cell
            .as_ref()
            .map(|c| [-c.grad[0], -c.grad[1], -c.grad[2]])
    }

    /// Work, dissipation and the last contact virial of a periodic world.
    pub fn energy_ledger(&self) -> Option<EnergyLedger> {
        self.cell.as_ref().map(|c| c.ledger)
    }

    /// Principal contact stresses σ_kk = (1/V) Σ ℓ_k F_k of the last force
    /// evaluation, compression positive (periodic worlds).
    pub fn cell_stress(&self) -> Option<[f64; 3]> {
        self.cell.as_ref().map(|c| {
            let v = c.volume::<D>();
            let mut s = [0.0; 3];
            for (k, o) in s.iter_mut().enumerate().take(D::D) {
                *o = c.ledger.virial[k] / v;
            }
            s
        })
    }

    /// Change how the periodic cell deforms from the next step on (the
    /// controller's integral state starts again from zero).
    pub fn set_cell_control(&mut self, control: CellControl) -> Result<(), DemError> {
        control.validate(D::D)?;
        let dt = self.cfg.dt;
        let c = self
            .cell
            .as_mut()
            .ok_or_else(|| DemError::Setup("cell control needs a periodic domain".into()))?;
        c.control = control;
        c.integral = 0.0;
        if let CellControl::Rate(r) = control {
            for (g, r) in c.grad.iter_mut().zip(r).take(D::D) {
                *g = -r;
            }
            check_rates::<D>(c, dt)?;
        }
        Ok(())
    }

    /// Wrap positions into the cell and take the build's references.
    pub(super) fn wrap_into_cell(&mut self) {
        let Some(c) = self.cell.as_mut() else {
            return;
        };
        let len = c.lengths;
        self.x.par_chunks_mut(CHUNK).for_each(|xc| {
            for p in xc.iter_mut() {
                *p = D::V::from_fn(|k| wrap_component(p.get(k), len[k]));
            }
        });
        c.ref_lengths = len;
    }

    /// Refuse what the cell cannot do: walls, and sides shorter than twice
    /// the list cutoff (one image at most in range).
    pub(super) fn check_cell(&self) -> Result<(), DemError> {
        let Some(c) = &self.cell else {
            return Ok(());
        };
        if !self.walls.is_empty() {
            return Err(DemError::Setup(
                "a periodic cell has no walls (every axis is periodic; a wall across a periodic axis cannot be)".into(),
            ));
        }
        let cut = 2.0 * self.r_max() + self.effective_skin();
        for k in 0..D::D {
            if c.lengths[k].is_nan() || c.lengths[k] < 2.0 * cut {
                return Err(DemError::Setup(format!(
                    "the periodic cell's side {} is {:.4e} m, shorter than twice the neighbour cutoff 2 r_max + skin = {:.4e} m",
                    k + 1,
                    c.lengths[k],
                    cut
                )));
            }
        }
        Ok(())
    }

    /// After a force evaluation: add its pairs' dissipation (and, after a
    /// step, the boundary work of the step) to the ledger, then let the
    /// controller set the next step's velocity gradient.
    pub(super) fn settle_ledger(&mut self, stepped: bool) -> Result<(), DemError> {
        if self.cell.is_none() {
            return Ok(());
        }
        let pe = &self.pair_energy;
        let n = pe.len();
        let parts: Vec<(f64, f64, D::V, D::V)> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut s = (0.0, 0.0, D::V::zero(), D::V::zero());
                for e in &pe[c * CHUNK..((c + 1) * CHUNK).min(n)] {
                    s.0 += e.friction;
                    s.1 += e.damping;
                    s.2 += e.virial;
                    s.3 += e.stiffness;
                }
                s
            })
            .collect();
        let (fric, damp, vir, stiff) = parts
            .into_iter()
            .fold((0.0, 0.0, D::V::zero(), D::V::zero()), |a, b| {
                (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3)
            });
        let dt = self.cfg.dt;
        let c = self.cell.as_mut().expect("checked above");
        let mut virial = [0.0; 3];
        for (k, v) in virial.iter_mut().enumerate().take(D::D) {
            *v = vir.get(k);
        }
        if stepped {
            let prev = if c.have_virial {
                c.ledger.virial
            } else {
                virial
            };
            let mut p = 0.0;
            for k in 0..D::D {
                p -= c.grad[k] * 0.5 * (prev[k] + virial[k]);
            }
            c.ledger.work += p * dt;
            c.have_virial = true;
        }
        c.ledger.friction += fric;
        c.ledger.damping += damp;
        c.ledger.virial = virial;
        let v = c.volume::<D>();
        let density = c.mass / v;
        let mut reading = CellReading::default();
        for k in 0..D::D {
            c.ledger.stiffness[k] = stiff.get(k);
            reading.stress[k] = virial[k] / v;
            reading.stiffness[k] = stiff.get(k) / v;
            reading.wave_time[k] = c.lengths[k] * (density / reading.stiffness[k]).sqrt();
        }
        let rates = c.control.strain_rates(D::D, &reading, &mut c.integral, dt);
        for (g, r) in c.grad.iter_mut().zip(rates).take(D::D) {
            *g = -r;
        }
        check_rates::<D>(c, dt)
    }
}

fn check_rates<D: Dim>(c: &CellState, dt: f64) -> Result<(), DemError> {
    for k in 0..D::D {
        let factor = 1.0 + c.grad[k] * dt;
        if factor.is_nan() || factor <= 0.5 {
            return Err(DemError::Setup(format!(
                "a strain rate of {:.4e}/s along axis {} would shrink the cell by half or more in one step of {dt:.3e} s",
                -c.grad[k],
                k + 1
            )));
        }
    }
    Ok(())
}
