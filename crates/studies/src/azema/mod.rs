//! Azéma, Preechawuttipong & Radjai (2016): 2D binary mixtures of disks and
//! rounded-cap rectangles (rcr) at rcr fraction α and homogeneity M*,
//! compacted isotropically and sheared in a biaxial test between walls
//! (spec §4, seed 003).
//!
//! `simulate`: a disk gas compressed with μ = 0 into a dense packing (C.1's
//! CHOICE alternative to the deposition), the rcr hosts chosen by the Lacey
//! construction (`construct`, |M − M*| < 0.01), the isotropic compaction of
//! the mixture (g = 0, μ = 0) until φ and Z hold, then the biaxial test: the
//! top wall at a constant strain rate (I = ε̇√(m̄/σ₀)), the right wall at σ₀,
//! one output every Δε_q with the contact stress (5), the tensors (A1)/(A2)
//! and the harmonic fits of (6) (`analysis::fabric`, shared with Kruyt),
//! partials and the stress partition by contact type, and the wall
//! stresses. `analyse`: the residual state's means. `aggregate`: the
//! published summary and series.
//!
//! The paper used contact dynamics; this is the spec's soft-DEM substitute
//! (C.2: linear spring–dashpot, k_n/σ₀ = 10⁴, e_n = 0.1, two-point side–side
//! contacts). Every CHOICE of C.1/C.5 is a parameter with the spec's default.

mod aggregate;
mod analyse;
pub mod construct;
pub mod params;
mod simulate;

pub use params::AzemaParams;
use pipeline::{Stage, Study};

/// The Azéma study's declaration.
pub static DECL: contract::StudyDecl = contract::StudyDecl {
    name: "azema",
    title: "Study 3: binary disk / rounded-cap rectangle mixtures under biaxial compression (Azéma et al. 2016)",
    summary: "strength, packing fraction, fabric and force anisotropies, stress partition",
    params: AzemaParams::DECLS,
    tables: contract::azema::PUBLISHED,
};

pub struct Azema;

impl Study for Azema {
    fn decl(&self) -> &'static contract::StudyDecl {
        &DECL
    }
    fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)> {
        vec![
            ("simulate", Box::new(simulate::Simulate)),
            ("analyse", Box::new(analyse::Analyse)),
            ("aggregate", Box::new(aggregate::Aggregate)),
        ]
    }
    fn check(&self, params: &pipeline::Params) -> Vec<(&'static str, String)> {
        let Ok(p) = AzemaParams::read(params) else {
            // a value of the wrong type is the loader's own problem
            return vec![];
        };
        let mut out = vec![];
        if !(p.eta > 0.0 && p.eta < 1.0) {
            out.push((
                "eta",
                format!(
                    "the rcr elongation η must be inside (0, 1) (got {}): η = 0 is a disk, η = 1 a segment without caps (cap radius (1 − η)R ≤ 0)",
                    p.eta
                ),
            ));
        }
        let n = p.n_particles as f64;
        let hosts = (p.alpha * n).round();
        if (hosts == 0.0 || hosts == n) && p.m_star != 0.0 {
            out.push((
                "m_star",
                format!(
                    "M* = {} is unreachable for α = {}: with one kind of particle only there is no mixture to arrange (use M* = 0)",
                    p.m_star, p.alpha
                ),
            ));
        } else if hosts > 0.0 && hosts < n && (hosts < 2.0 || n - hosts < 2.0) {
            out.push((
                "alpha",
                format!(
                    "α = {} leaves fewer than two particles of one kind among {}: the Lacey M is undefined",
                    p.alpha, p.n_particles
                ),
            ));
        }
        out
    }
}
