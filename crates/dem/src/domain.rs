//! The space the particles live in: open, or a periodic cell that deforms
//! homogeneously, with its stress controller and energy ledger.
//!
//! **Periodic cell (decision).** The cell is the box `[0, L₁) × [0, L₂) (× [0, L₃))`
//! with its lower corner at the origin, periodic along every axis; its shape is
//! orthorhombic (a diagonal cell matrix diag(L)), which is what biaxial and
//! triaxial tests need. A sheared cell (full cell matrix, Lees–Edwards) would
//! add off-diagonal terms to [`PeriodicCell`] and to the image rule; nothing
//! else in the engine assumes the diagonal form. Kinematics follow spec §5 D.1
//! (Yade `Cell.velGrad`, LAMMPS `fix deform remap v`):
//!
//! - the stored velocity of a particle is its *fluctuating* velocity ṽ;
//!   positions advance as `x ← x + (ṽ + G·x) Δt` and the cell as
//!   `L ← L (1 + G Δt)`, with the velocity gradient G = diag(L̇/L), so the
//!   affine part keeps fractional coordinates fixed;
//! - branch vectors are minimum images, and the relative velocity at a
//!   contact gains the affine term `G·ℓ`;
//! - positions are wrapped into the cell at every neighbour-list build (in
//!   between they may stray outside by less than the skin, which the minimum
//!   image absorbs); [`crate::World::particles`] reports wrapped positions;
//! - the list stays valid while `2 max|u| + e (2 r_max + skin) < skin`, with u
//!   the displacement from the affinely mapped reference position and e the
//!   largest cell stretch since the build;
//! - every cell side must stay longer than twice the list cutoff
//!   `2 r_max + skin`, so that one image at most is in range (checked each step).
//!
//! A periodic cell has no walls (a wall is never responsible for periodicity,
//! and a wall across a periodic axis is a set-up error).
//!
//! **Energy ledger.** A periodic world keeps, summed in a fixed order (so
//! bitwise independent of the thread count): the boundary work
//! W = ∫ σ:dε V (trapezoidal in time), the frictional dissipation (per step
//! of a sliding contact μF_n |Δs_slip|, the slip being what the Coulomb cap
//! cuts from the trial spring, (|F_s| − μF_n)/k_t) and the viscous dissipation (the dashpots' power, −(F_n − F_n^el) v_n Δt
//! plus γ_t |v_t|² Δt while sticking), and the contact virial Σ ℓ⊗F of the last
//! evaluation, from which the stress controller reads the stress. Then
//! W − ΔU − ΔE_kin = D_fric + D_damp up to the time discretisation (engine test).

use crate::error::DemError;

/// Where the particles live.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub enum Domain {
    /// Unbounded space (walls bound it).
    #[default]
    Open,
    /// A periodic cell with its lower corner at the origin.
    Periodic(PeriodicCell),
}

/// An orthorhombic periodic cell (see the module notes).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PeriodicCell {
    /// Side lengths (m); entries past the dimension are ignored.
    pub lengths: [f64; 3],
    /// How the cell deforms, read at every step.
    pub control: CellControl,
}

impl PeriodicCell {
    /// A cell of the given sides that does not deform.
    pub fn fixed(lengths: [f64; 3]) -> Self {
        PeriodicCell {
            lengths,
            control: CellControl::Rate([0.0; 3]),
        }
    }
}

/// How a periodic cell deforms. Rates are strain rates, **compression
/// positive** (ε̇ = −L̇/L), in 1/s; stresses are compression positive, in Pa
/// (2D: N/m).
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum CellControl {
    /// Fixed strain rates per axis.
    Rate([f64; 3]),
    /// Every axis is servo-controlled on its own stress towards `p0`:
    /// ε̇_k = `max_rate` · clamp(`gain` (p0 − σ_k)/p0, −1, 1) (isotropic
    /// compaction and relaxation).
    Isotropic { p0: f64, max_rate: f64, gain: f64 },
    /// Axis `axis` at the strain rate `rate`; the other axes share one strain
    /// rate that holds the mean stress p = tr σ / D at `p0`: the volume-keeping
    /// rate as feed-forward plus proportional + integral terms in strain,
    /// ε̇_c = −rate/(D−1) + |rate| (kp e + ki ∫ e |dε_axis|), e = (p0 − p)/p0.
    ConstantMean {
        axis: usize,
        rate: f64,
        p0: f64,
        kp: f64,
        ki: f64,
    },
    /// As `ConstantMean`, but holding the mean stress of the other axes at
    /// `sigma` (a constant lateral stress), without feed-forward.
    ConstantLateral {
        axis: usize,
        rate: f64,
        sigma: f64,
        kp: f64,
        ki: f64,
    },
}

impl CellControl {
    /// A clear error for controls no cell can follow: a non-finite or
    /// negative target stress, an axis the cell does not have, gains that are
    /// not finite and non-negative.
    pub fn validate(&self, dim: usize) -> Result<(), DemError> {
        let bad = |m: String| Err(DemError::Setup(m));
        let finite = |x: f64| x.is_finite();
        match *self {
            CellControl::Rate(r) => {
                if !r[..dim].iter().all(|&x| finite(x)) {
                    return bad(format!("cell strain rates must be finite, got {r:?}"));
                }
            }
            CellControl::Isotropic { p0, max_rate, gain } => {
                if !(p0 > 0.0 && finite(p0)) {
                    return bad(format!("the target pressure must be positive, got {p0}"));
                }
                if !(max_rate > 0.0 && finite(max_rate) && gain > 0.0 && finite(gain)) {
                    return bad(format!(
                        "isotropic servo: max_rate and gain must be positive, got {max_rate} and {gain}"
                    ));
                }
            }
            CellControl::ConstantMean {
                axis,
                rate,
                p0: s,
                kp,
                ki,
            }
            | CellControl::ConstantLateral {
                axis,
                rate,
                sigma: s,
                kp,
                ki,
            } => {
                if axis >= dim {
                    return bad(format!(
                        "the loading axis {axis} is not an axis of a {dim}D cell"
                    ));
                }
                if !(s > 0.0 && finite(s)) {
                    return bad(format!("the target stress must be positive, got {s}"));
                }
                if !(finite(rate) && kp >= 0.0 && finite(kp) && ki >= 0.0 && finite(ki)) {
                    return bad(format!(
                        "servo: rate, kp and ki must be finite (gains ≥ 0), got {rate}, {kp}, {ki}"
                    ));
                }
            }
        }
        Ok(())
    }

    /// The strain rates (compression positive) for the next step, from the
    /// current contact stress (compression positive) and the integral state.
    pub(crate) fn strain_rates(
        &self,
        dim: usize,
        stress: [f64; 3],
        integral: &mut f64,
        dt: f64,
    ) -> [f64; 3] {
        let mut out = [0.0; 3];
        match *self {
            CellControl::Rate(r) => out[..dim].copy_from_slice(&r[..dim]),
            CellControl::Isotropic { p0, max_rate, gain } => {
                for k in 0..dim {
                    out[k] = max_rate * (gain * (p0 - stress[k]) / p0).clamp(-1.0, 1.0);
                }
            }
            CellControl::ConstantMean {
                axis,
                rate,
                p0: target,
                kp,
                ki,
            }
            | CellControl::ConstantLateral {
                axis,
                rate,
                sigma: target,
                kp,
                ki,
            } => {
                let lateral = matches!(self, CellControl::ConstantLateral { .. });
                let (sum, count) = (0..dim)
                    .filter(|&k| !lateral || k != axis)
                    .fold((0.0, 0.0), |(s, c), k| (s + stress[k], c + 1.0));
                let e = (target - sum / count) / target;
                *integral += e * rate.abs() * dt;
                // feed-forward: the lateral rate of an isotropic elastic cell
                // whose stress follows its volume (ConstantMean: the volume
                // kept, −rate/(D−1)); the PI terms correct the rest
                // (dilatancy, anisotropy)
                let ff = if lateral {
                    0.0
                } else {
                    -rate / (dim as f64 - 1.0).max(1.0)
                };
                let lat = ff + rate.abs() * (kp * e + ki * *integral);
                for (k, o) in out.iter_mut().enumerate().take(dim) {
                    *o = if k == axis { rate } else { lat };
                }
            }
        }
        out
    }
}

/// Cumulative energies of a periodic world (J; 2D: J/m) and the contact
/// virial of the last force evaluation (see the module notes).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct EnergyLedger {
    /// Work done on the particles by the cell's deformation.
    pub work: f64,
    /// Frictional dissipation in sliding contacts.
    pub friction: f64,
    /// Viscous dissipation in the contact dashpots.
    pub damping: f64,
    /// Σ_c ℓ_k F_k per axis (ℓ from j to i, F on i): the contact stress times
    /// the volume, compression positive.
    pub virial: [f64; 3],
}

/// The minimum image of a separation, component by component: valid while
/// |d_k| < 1.5 L_k, which wrapping at every list build guarantees.
#[inline(always)]
pub(crate) fn image_component(d: f64, len: f64, inv: f64) -> f64 {
    let s = d * inv;
    d - len * (((s > 0.5) as i32 - (s < -0.5) as i32) as f64)
}

/// Wrap a coordinate into `[0, len)`.
#[inline]
pub(crate) fn wrap_component(x: f64, len: f64) -> f64 {
    let w = x - len * (x / len).floor();
    if w >= len || w < 0.0 { 0.0 } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_and_wrap() {
        let (l, inv) = (2.0, 0.5);
        assert_eq!(image_component(0.9, l, inv), 0.9);
        assert_eq!(image_component(1.1, l, inv), 1.1 - 2.0);
        assert_eq!(image_component(-1.1, l, inv), -1.1 + 2.0);
        assert_eq!(image_component(2.9, l, inv), 2.9 - 2.0);
        assert_eq!(wrap_component(-0.25, l), 1.75);
        assert_eq!(wrap_component(2.5, l), 0.5);
        assert_eq!(wrap_component(2.0, l), 0.0);
        assert_eq!(wrap_component(-1e-18, l), 0.0);
    }

    #[test]
    fn constant_mean_integral_removes_the_offset() {
        // a plant whose p falls linearly with the lateral compression deficit:
        // with the integral term the error goes to zero
        let c = CellControl::ConstantMean {
            axis: 0,
            rate: 1.0,
            p0: 1.0,
            kp: 100.0,
            ki: 2000.0,
        };
        let mut integral = 0.0;
        let (mut e1, mut e2) = (0.0f64, 0.0f64);
        let dt = 1e-5;
        let modulus = 100.0;
        let mut last = 0.0;
        for _ in 0..200_000 {
            // p = 1 + M (ε₁ + ε₂ − 0.5 ε₁)  (needs ε₂ = −ε₁/2 to hold p)
            let p = 1.0 + modulus * (0.5 * e1 + e2);
            let r = c.strain_rates(2, [p, p, 0.0], &mut integral, dt);
            e1 += r[0] * dt;
            e2 += r[1] * dt;
            last = (p - 1.0).abs();
        }
        assert!(last < 1e-4, "offset {last}");
    }
}
