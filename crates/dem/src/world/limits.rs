//! Time-step limits of a world: the critical step and the hard stability limit.

use super::World;
use crate::contact::LawKind;
use crate::error::DemError;
use crate::math::Dim;
use crate::timestep;

impl<D: Dim> World<D> {
    /// Undamped critical time step: linear law 2√(m*_min/kn) over every
    /// species pair present (walls: m* = m); Hertz law the smallest Rayleigh
    /// time. `{fraction_of_critical: f}` in a scenario means `f` times this.
    pub fn critical_dt(&self) -> f64 {
        self.time_limits().0
    }

    /// The hard limit above which a run is refused: the damped linear limit
    /// (2/ω)(√(1+ζ²)−ζ), or the Rayleigh time for Hertz.
    pub fn stability_limit(&self) -> f64 {
        self.time_limits().1
    }

    fn time_limits(&self) -> (f64, f64) {
        let ns = self.table.species();
        // smallest mass per species
        let mut mmin = vec![f64::INFINITY; ns];
        let mut rmin = vec![f64::INFINITY; ns];
        for k in 0..self.len() {
            let s = self.species[k] as usize;
            mmin[s] = mmin[s].min(self.mass(k));
            rmin[s] = rmin[s].min(self.r[k]);
        }
        match self.cfg.contact.law {
            LawKind::Linear => {
                let mut crit = f64::INFINITY;
                let mut lim = f64::INFINITY;
                let mut consider = |kn: f64, cn: f64, ms: f64| {
                    if kn > 0.0 && ms.is_finite() {
                        let zeta = cn / (2.0 * kn.sqrt());
                        crit = crit.min(timestep::linear_critical_dt(kn, ms));
                        lim = lim.min(timestep::linear_stability_limit(kn, ms, zeta.min(1.0)));
                    }
                };
                for a in 0..ns {
                    for b in 0..ns {
                        let p = self.table.get(a, b);
                        if mmin[a].is_finite() && mmin[b].is_finite() {
                            consider(p.kn, p.cn, mmin[a] * mmin[b] / (mmin[a] + mmin[b]));
                        }
                    }
                    for &ws in &self.wall_species {
                        let p = self.table.get(a, ws as usize);
                        consider(p.kn, p.cn, mmin[a]);
                    }
                }
                (crit, lim)
            }
            LawKind::HertzMindlin => {
                let mut t = f64::INFINITY;
                for s in 0..ns {
                    if rmin[s].is_finite() {
                        t = t.min(timestep::rayleigh_time(rmin[s], &self.materials[s]));
                    }
                }
                (t, t)
            }
        }
    }

    /// Refuse a time step above [`World::stability_limit`].
    pub fn check_time_step(&self) -> Result<(), DemError> {
        let lim = self.stability_limit();
        if self.cfg.dt > lim || !(self.cfg.dt > 0.0) {
            let what = match self.cfg.contact.law {
                LawKind::Linear => {
                    "linear spring–dashpot: (2/ω)(√(1+ζ²) − ζ) with ω = √(kn/m*_min)".to_string()
                }
                LawKind::HertzMindlin => {
                    "Hertz–Mindlin: Rayleigh time of the smallest particle".to_string()
                }
            };
            return Err(DemError::TimeStepTooLarge {
                dt: self.cfg.dt,
                limit: lim,
                what,
            });
        }
        Ok(())
    }
}
