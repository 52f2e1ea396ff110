//! Contact stress, fabric and force anisotropies of 2D packings by the
//! tensor method (spec §4 C.3 and §5 D.2): one implementation for the
//! Kruyt and the Azéma studies.
//!
//! Conventions (spec §1.1, C.3):
//! - a contact's normal `n` points from particle j to particle i, its
//!   tangent is `t = n` rotated by +90°; `branch` ℓ joins the centres (the
//!   segment midpoints for rounded-cap rectangles) from j to i, across the
//!   periodic image where there is one; `force` is the force on i (from j);
//! - stress is **compression positive**: σ = (1/V) Σ_c sym(f^c ⊗ ℓ^c), which
//!   is positive for repulsive contacts; σ₁ ≥ σ₂ are its principal values and
//!   e₁, e₂ their directions; p = (σ₁+σ₂)/2, q = (σ₁−σ₂)/2;
//! - the tensors of (A1), averaged over all N_c contacts: F = ⟨n⊗n⟩,
//!   χ^ln = ⟨ℓ_n n⊗n⟩, χ^lt = sym⟨ℓ_t n⊗t⟩, χ^fn = ⟨f_n n⊗n⟩,
//!   χ^ft = sym⟨f_t n⊗t⟩, χ^l = χ^ln + χ^lt, χ^f = χ^fn + χ^ft;
//! - the anisotropies of (A2) take every tensor's components along the
//!   **stress's** principal directions (X₁ = e₁·X·e₁), not each tensor's own
//!   eigenvalues, so that signed (negative) anisotropies appear:
//!   a_c = 2(F₁−F₂)/(F₁+F₂), a_ln = 2(χ₁^ln−χ₂^ln)/tr χ^ln − a_c,
//!   a_lt = 2(χ₁^l−χ₂^l)/tr χ^l − a_c − a_ln, a_fn = 2(χ₁^fn−χ₂^fn)/tr χ^fn − a_c,
//!   a_ft = 2(χ₁^f−χ₂^f)/tr χ^f − a_c − a_fn;
//! - with this orientation of t, tangential forces that resist the shear
//!   give a_ft > 0 (Kruyt's f̄_t = −a_t f₀ sin 2(θ−θ₀) is a_ft = a_t, tested);
//! - partial anisotropies by contact type (9)–(10) sum the partial tensors
//!   over the type's contacts but normalise by the **total** N_c and the
//!   total traces, so they add up to the totals exactly; the partial
//!   stresses (11)–(12) give q_ξ = ½(e₁·σ_ξ·e₁ − e₂·σ_ξ·e₂) in the total
//!   stress's frame, and Σ_ξ q_ξ / p = q/p exactly.
//!
//! The harmonic fits of (6) ([`harmonic_fits_2d`]) are the second method:
//! contacts binned by orientation θ ∈ [0, π), and per bin the contact
//! density and the mean ℓ_n, ℓ_t, f_n, f_t fitted with the forms of (6).
//! Decision: the forms are linear in their Fourier coefficients
//! (c₀ + A cos 2θ + B sin 2θ, with the bin-average of cos 2θ and sin 2θ over
//! each bin, so the bin width biases nothing), so each fit is the exact
//! least-squares solution of a 3×3 (or 2×2) normal system rather than an
//! iterative minimisation; a = √(A²+B²)/c₀ with its direction, and the
//! signed value along e₁ for comparison with the tensor method. For the
//! tangential forms, whose sign convention differs between the papers, the
//! fits use ⟨f_t⟩(θ) = −⟨f_n⟩ a_ft sin 2(θ−θ_ft) and
//! ⟨ℓ_t⟩(θ) = −⟨ℓ_n⟩ a_lt sin 2(θ−θ_lt) (Kruyt's sign, with t = n rotated by
//! +90°), so that a positive a_ft or a_lt means the same in both methods.
//!
//! For branch vectors along the normal and of one length, the tensor
//! method makes (σ₁−σ₂)/(σ₁+σ₂) = ½(a_c + a_fn + a_ft) an identity (tested);
//! in general q/p ≈ ½(a_c + a_ln + a_lt + a_fn + a_ft) up to cross terms.

use thiserror::Error;

/// One contact of a 2D packing (see the module notes for the conventions).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Contact2 {
    /// Unit normal from j to i.
    pub normal: [f64; 2],
    /// Branch vector from j to i (m).
    pub branch: [f64; 2],
    /// Force on i (N).
    pub force: [f64; 2],
    /// Contact type (e.g. 0 = disk–disk, 1 = disk–rcr, 2 = rcr–rcr), below
    /// [`fabric_2d`]'s `kinds`.
    pub kind: usize,
}

/// A symmetric 2×2 tensor `[xx, yy, xy]`.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Sym2 {
    pub xx: f64,
    pub yy: f64,
    pub xy: f64,
}

impl Sym2 {
    fn add_outer(&mut self, a: [f64; 2], b: [f64; 2], w: f64) {
        // sym(a ⊗ b) · w
        self.xx += w * a[0] * b[0];
        self.yy += w * a[1] * b[1];
        self.xy += w * 0.5 * (a[0] * b[1] + a[1] * b[0]);
    }
    fn scaled(self, s: f64) -> Sym2 {
        Sym2 {
            xx: self.xx * s,
            yy: self.yy * s,
            xy: self.xy * s,
        }
    }
    pub fn trace(&self) -> f64 {
        self.xx + self.yy
    }
    /// e·X·e for a unit vector e.
    pub fn along(&self, e: [f64; 2]) -> f64 {
        self.xx * e[0] * e[0] + self.yy * e[1] * e[1] + 2.0 * self.xy * e[0] * e[1]
    }
    /// Principal values (larger first) and the angle of the first one's
    /// direction in (−π/2, π/2].
    pub fn principal(&self) -> (f64, f64, f64) {
        let m = 0.5 * (self.xx + self.yy);
        let r = (0.25 * (self.xx - self.yy).powi(2) + self.xy * self.xy).sqrt();
        let theta = 0.5 * (2.0 * self.xy).atan2(self.xx - self.yy);
        (m + r, m - r, theta)
    }
}

/// The five anisotropies of (A2) (or one contact type's part of them).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Anisotropy {
    pub a_c: f64,
    pub a_ln: f64,
    pub a_lt: f64,
    pub a_fn: f64,
    pub a_ft: f64,
}

impl Anisotropy {
    /// ½(a_c + a_ln + a_lt + a_fn + a_ft): the tensor method's estimate of q/p.
    pub fn half_sum(&self) -> f64 {
        0.5 * (self.a_c + self.a_ln + self.a_lt + self.a_fn + self.a_ft)
    }
}

/// What [`fabric_2d`] measures.
#[derive(Clone, Debug, PartialEq)]
pub struct Fabric2 {
    /// Contacts counted.
    pub contacts: usize,
    /// Contact stress, compression positive (Pa·m in 2D: N/m).
    pub stress: Sym2,
    pub sigma1: f64,
    pub sigma2: f64,
    /// Angle of e₁, the major principal direction of the stress (rad).
    pub theta_sigma: f64,
    pub p: f64,
    pub q: f64,
    pub total: Anisotropy,
    /// Per contact type: its share of the anisotropies (they sum to `total`).
    pub partial: Vec<Anisotropy>,
    /// Per contact type: its partial stress.
    pub partial_stress: Vec<Sym2>,
    /// Per contact type: q_ξ in the total stress's principal frame
    /// (Σ q_ξ = q).
    pub partial_q: Vec<f64>,
    /// Per contact type: fraction of the contacts (k_dd, k_dr, k_rr).
    pub fraction: Vec<f64>,
    /// The tensors of (A1), averaged over all contacts.
    pub fabric: Sym2,
    pub chi_ln: Sym2,
    pub chi_lt: Sym2,
    pub chi_fn: Sym2,
    pub chi_ft: Sym2,
}

/// Why [`fabric_2d`] cannot measure.
#[derive(Debug, Error, PartialEq)]
pub enum FabricError {
    #[error("no contacts")]
    NoContacts,
    #[error("area {0} is not positive")]
    Area(f64),
    #[error("contact {index} has type {kind}, but only {kinds} types were declared")]
    Kind {
        index: usize,
        kind: usize,
        kinds: usize,
    },
    #[error("contact {0} has a normal that is not a unit vector")]
    Normal(usize),
    #[error("the mean normal force is not positive ({0}): no compressive packing")]
    NotCompressive(f64),
}

/// Stress, fabric and force anisotropies of `contacts` in a cell of area
/// `area`, with partial quantities for contact types `0..kinds`.
pub fn fabric_2d(contacts: &[Contact2], area: f64, kinds: usize) -> Result<Fabric2, FabricError> {
    if contacts.is_empty() {
        return Err(FabricError::NoContacts);
    }
    if !(area > 0.0) {
        return Err(FabricError::Area(area));
    }
    let nc = contacts.len() as f64;
    let kinds = kinds.max(1);
    let mut stress = Sym2::default();
    let mut parts = vec![[Sym2::default(); 6]; kinds];
    for (k, c) in contacts.iter().enumerate() {
        if c.kind >= kinds {
            return Err(FabricError::Kind {
                index: k,
                kind: c.kind,
                kinds,
            });
        }
        let n = c.normal;
        if ((n[0] * n[0] + n[1] * n[1]) - 1.0).abs() > 1e-9 {
            return Err(FabricError::Normal(k));
        }
        let t = [-n[1], n[0]];
        let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
        let (ln, lt) = (dot(c.branch, n), dot(c.branch, t));
        let (fnn, ft) = (dot(c.force, n), dot(c.force, t));
        stress.add_outer(c.force, c.branch, 1.0);
        let p = &mut parts[c.kind];
        // fabric, χ^ln, χ^lt, χ^fn, χ^ft, partial stress (sums; divided below)
        p[0].add_outer(n, n, 1.0);
        p[1].add_outer(n, n, ln);
        p[2].add_outer(n, t, lt);
        p[3].add_outer(n, n, fnn);
        p[4].add_outer(n, t, ft);
        p[5].add_outer(c.force, c.branch, 1.0);
    }
    let stress = stress.scaled(1.0 / area);
    let (sigma1, sigma2, theta_sigma) = stress.principal();
    let e1 = [theta_sigma.cos(), theta_sigma.sin()];
    let e2 = [-e1[1], e1[0]];
    let sum = |j: usize| {
        parts.iter().fold(Sym2::default(), |a, p| Sym2 {
            xx: a.xx + p[j].xx,
            yy: a.yy + p[j].yy,
            xy: a.xy + p[j].xy,
        })
    };
    let avg = |s: Sym2| s.scaled(1.0 / nc);
    let (fab, cln, clt, cfn, cft) = (
        avg(sum(0)),
        avg(sum(1)),
        avg(sum(2)),
        avg(sum(3)),
        avg(sum(4)),
    );
    if !(cfn.trace() > 0.0) {
        return Err(FabricError::NotCompressive(cfn.trace()));
    }
    // totals' traces: the normalisation of every part
    let tr_f = fab.trace();
    let tr_l = cln.trace() + clt.trace();
    let tr_ln = cln.trace();
    let tr_fn = cfn.trace();
    let tr_ff = cfn.trace() + cft.trace();
    let d = |s: Sym2| s.along(e1) - s.along(e2);
    let aniso = |f: Sym2, ln: Sym2, lt: Sym2, fnn: Sym2, ft: Sym2| {
        let a_c = 2.0 * d(f) / tr_f;
        let a_ln = 2.0 * d(ln) / tr_ln - a_c;
        let a_lt = 2.0 * (d(ln) + d(lt)) / tr_l - a_c - a_ln;
        let a_fn = 2.0 * d(fnn) / tr_fn - a_c;
        let a_ft = 2.0 * (d(fnn) + d(ft)) / tr_ff - a_c - a_fn;
        Anisotropy {
            a_c,
            a_ln,
            a_lt,
            a_fn,
            a_ft,
        }
    };
    let total = aniso(fab, cln, clt, cfn, cft);
    let mut partial = vec![];
    let mut partial_stress = vec![];
    let mut partial_q = vec![];
    let mut fraction = vec![];
    for p in &parts {
        partial.push(aniso(avg(p[0]), avg(p[1]), avg(p[2]), avg(p[3]), avg(p[4])));
        let s = p[5].scaled(1.0 / area);
        partial_q.push(0.5 * (s.along(e1) - s.along(e2)));
        partial_stress.push(s);
        fraction.push(p[0].trace() / nc);
    }
    Ok(Fabric2 {
        contacts: contacts.len(),
        stress,
        sigma1,
        sigma2,
        theta_sigma,
        p: 0.5 * (sigma1 + sigma2),
        q: 0.5 * (sigma1 - sigma2),
        total,
        partial,
        partial_stress,
        partial_q,
        fraction,
        fabric: fab,
        chi_ln: cln,
        chi_lt: clt,
        chi_fn: cfn,
        chi_ft: cft,
    })
}

/// One fitted harmonic: amplitude (≥ 0), its direction, and the signed
/// amplitude along the stress's major direction e₁ (a cos 2(θ_a − θ_σ)),
/// comparable with the tensor method's value.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Harmonic {
    pub a: f64,
    pub theta: f64,
    pub along_sigma: f64,
    /// Root-mean-square residual of the fit, relative to the mean.
    pub rms: f64,
}

/// The harmonic fits of (6).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct HarmonicFits {
    pub a_c: Harmonic,
    pub a_ln: Harmonic,
    pub a_lt: Harmonic,
    pub a_fn: Harmonic,
    pub a_ft: Harmonic,
    /// ⟨ℓ_n⟩ and ⟨f_n⟩ from the fits' constant terms.
    pub mean_ln: f64,
    pub mean_fn: f64,
}

/// Least squares of y ≈ c₀·k + A·C + B·S over bins (k = 1 with a constant
/// term, 0 without), where C, S are the bin averages of cos 2θ, sin 2θ.
fn fit_fourier(y: &[f64], c: &[f64], s: &[f64], constant: bool) -> (f64, f64, f64, f64) {
    let cols: Vec<Vec<f64>> = if constant {
        vec![vec![1.0; y.len()], c.to_vec(), s.to_vec()]
    } else {
        vec![c.to_vec(), s.to_vec()]
    };
    let m = cols.len();
    let mut a = vec![vec![0.0; m + 1]; m];
    for i in 0..m {
        for j in 0..m {
            a[i][j] = cols[i].iter().zip(&cols[j]).map(|(x, z)| x * z).sum();
        }
        a[i][m] = cols[i].iter().zip(y).map(|(x, z)| x * z).sum();
    }
    // Gauss–Jordan with partial pivoting (3×3 at most)
    for i in 0..m {
        let piv = (i..m)
            .max_by(|&p, &q| a[p][i].abs().total_cmp(&a[q][i].abs()))
            .unwrap();
        a.swap(i, piv);
        let d = a[i][i];
        if d == 0.0 {
            return (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
        }
        for j in i..=m {
            a[i][j] /= d;
        }
        for r in 0..m {
            if r != i {
                let f = a[r][i];
                for j in i..=m {
                    a[r][j] -= f * a[i][j];
                }
            }
        }
    }
    let sol: Vec<f64> = a.iter().map(|row| row[m]).collect();
    let (c0, ca, cb) = if constant {
        (sol[0], sol[1], sol[2])
    } else {
        (0.0, sol[0], sol[1])
    };
    let ss: f64 = (0..y.len())
        .map(|k| (y[k] - c0 - ca * c[k] - cb * s[k]).powi(2))
        .sum();
    (c0, ca, cb, (ss / y.len() as f64).sqrt())
}

/// The harmonic fits of (6) over `bins` orientation bins of [0, π), with
/// the signed amplitudes taken along the stress direction `theta_sigma`
/// (from [`fabric_2d`]). Bins without contacts are left out of the fits of
/// the means.
pub fn harmonic_fits_2d(
    contacts: &[Contact2],
    bins: usize,
    theta_sigma: f64,
) -> Result<HarmonicFits, FabricError> {
    if contacts.is_empty() {
        return Err(FabricError::NoContacts);
    }
    let bins = bins.max(4);
    let w = std::f64::consts::PI / bins as f64;
    let mut count = vec![0.0; bins];
    let mut sums = vec![[0.0; 4]; bins];
    for (k, c) in contacts.iter().enumerate() {
        let n = c.normal;
        if ((n[0] * n[0] + n[1] * n[1]) - 1.0).abs() > 1e-9 {
            return Err(FabricError::Normal(k));
        }
        // θ in [0, π): n and −n are one orientation, and t turns with n,
        // so ℓ_t and f_t keep their sign
        let th = n[1].atan2(n[0]).rem_euclid(std::f64::consts::PI);
        let b = ((th / w) as usize).min(bins - 1);
        let t = [-n[1], n[0]];
        let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
        count[b] += 1.0;
        for (s, v) in sums[b].iter_mut().zip([
            dot(c.branch, n),
            dot(c.branch, t),
            dot(c.force, n),
            dot(c.force, t),
        ]) {
            *s += v;
        }
    }
    let nc = contacts.len() as f64;
    // bin averages of cos 2θ and sin 2θ
    let cb: Vec<f64> = (0..bins)
        .map(|b| ((2.0 * (b + 1) as f64 * w).sin() - (2.0 * b as f64 * w).sin()) / (2.0 * w))
        .collect();
    let sb: Vec<f64> = (0..bins)
        .map(|b| ((2.0 * b as f64 * w).cos() - (2.0 * (b + 1) as f64 * w).cos()) / (2.0 * w))
        .collect();
    let (c2s, s2s) = ((2.0 * theta_sigma).cos(), (2.0 * theta_sigma).sin());
    let harmonic = |c0: f64, ca: f64, cb: f64, rms: f64, tangential: bool| {
        // normal forms: A cos 2θ + B sin 2θ = c₀ a cos 2(θ − θ_a);
        // tangential forms: A cos 2θ + B sin 2θ = −c₀ a sin 2(θ − θ_a)
        let two_theta = if tangential {
            ca.atan2(-cb)
        } else {
            cb.atan2(ca)
        };
        // the signed amplitude of the part aligned with the stress frame
        let along = if tangential {
            (ca * s2s - cb * c2s) / c0
        } else {
            (ca * c2s + cb * s2s) / c0
        };
        Harmonic {
            a: (ca * ca + cb * cb).sqrt() / c0,
            theta: (0.5 * two_theta).rem_euclid(std::f64::consts::PI),
            along_sigma: along,
            rms: rms / c0.abs(),
        }
    };
    // contact density P(θ) = count / (N w)
    let density: Vec<f64> = count.iter().map(|&n| n / (nc * w)).collect();
    let (d0, da, db, drms) = fit_fourier(&density, &cb, &sb, true);
    let a_c = harmonic(d0, da, db, drms, false);
    let used: Vec<usize> = (0..bins).filter(|&b| count[b] > 0.0).collect();
    let mean = |q: usize| -> Vec<f64> { used.iter().map(|&b| sums[b][q] / count[b]).collect() };
    let cu: Vec<f64> = used.iter().map(|&b| cb[b]).collect();
    let su: Vec<f64> = used.iter().map(|&b| sb[b]).collect();
    let (l0, la, lb, lrms) = fit_fourier(&mean(0), &cu, &su, true);
    let (_, ta, tb, trms) = fit_fourier(&mean(1), &cu, &su, false);
    let (f0, fa, fb, frms) = fit_fourier(&mean(2), &cu, &su, true);
    let (_, ga, gb, grms) = fit_fourier(&mean(3), &cu, &su, false);
    Ok(HarmonicFits {
        a_c,
        a_ln: harmonic(l0, la, lb, lrms, false),
        a_lt: harmonic(l0, ta, tb, trms, true),
        a_fn: harmonic(f0, fa, fb, frms, false),
        a_ft: harmonic(f0, ga, gb, grms, true),
        mean_ln: l0,
        mean_fn: f0,
    })
}
