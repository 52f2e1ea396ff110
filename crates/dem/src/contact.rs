//! Contact laws: linear spring–dashpot and Hertz–Mindlin (LIGGGHTS
//! `model hertz tangential history`), both with a Cundall–Strack tangential
//! spring, and the per-interaction-pair parameter table.
//!
//! Conventions (spec §1.1): `n` points from the partner (particle j or the wall)
//! to particle i, overlap `delta > 0`, `vn = v_c·n < 0` when approaching, force
//! `F = Fn n + Ft` acts on i.
//!
//! **Damping/clipping treatment (decision).** The normal force is *not* clipped
//! by default: `Fn = kn δ − γn vn` may turn slightly attractive at the very end
//! of a contact, and the contact ends at δ = 0. With this treatment the damping
//! ratios below reproduce the input restitution exactly (linear law: the damped
//! oscillator; Hertz: the Tsuji/LIGGGHTS √(5/6) form is exact, spec §1.3 item 6),
//! which the restitution tests check to 1 %. Clipping (`Fn ≥ 0`) is available
//! as [`ContactOptions::limit_force`]; it raises the effective restitution
//! (0.71 → 0.727, 0.1 → 0.253, spec §1.2), exactly like LIGGGHTS `limitForce on`.

use crate::lanes::{F4, LaneVector, M4};
use crate::math::{Dim, Vector};

/// Which force law computes the stiffnesses.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum LawKind {
    /// Constant stiffnesses `kn`, `kt` (N/m), viscous damping from restitution.
    Linear,
    /// Hertz normal, Mindlin tangential stiffness growing with √(R* δ).
    HertzMindlin,
}

/// Material of a particle or wall.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Material {
    /// kg/m³ (for 2D disks with a disk mass model: kg/m³ times the thickness).
    pub density: f64,
    /// Pa; `f64::INFINITY` makes a rigid body.
    pub youngs_modulus: f64,
    pub poisson_ratio: f64,
}

/// How the tangential dashpot is chosen for the linear law.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum TangentialDamping {
    /// γt = 2 ζ √(m* kt) (spec CHOICE, default).
    FromKt,
    /// γt = γn (LIGGGHTS `model hooke`).
    EqualNormal,
    /// No tangential dashpot.
    None,
}

/// Damping ratio ζ of the linear oscillator whose restitution is `e`.
pub fn damping_ratio(e: f64) -> f64 {
    if e <= 0.0 {
        return 1.0;
    }
    let l = e.ln();
    -l / (std::f64::consts::PI * std::f64::consts::PI + l * l).sqrt()
}

/// Restitution of a linear oscillator with damping ratio ζ < 1.
pub fn restitution_of(zeta: f64) -> f64 {
    (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp()
}

/// Resolved parameters of one interaction pair (species a, species b).
/// Interpretation depends on [`LawKind`]:
/// - linear: `kn`, `kt` in N/m; `cn = 2ζn√kn`, `ct = 2ζt√kt` so that γ = c √m*;
/// - Hertz: `kn = 4/3 Y*`, `kt = 8 G*`; `cn = −2√(5/6) β √(2Y*)`,
///   `ct = −2√(5/6) β √(8G*)` so that γ = c √(m* √(R* δ)).
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct PairParams {
    pub kn: f64,
    pub kt: f64,
    pub cn: f64,
    pub ct: f64,
    pub mu: f64,
}

impl PairParams {
    /// Linear spring–dashpot pair.
    pub fn linear(
        kn: f64,
        kt: f64,
        restitution: f64,
        friction: f64,
        td: TangentialDamping,
    ) -> Self {
        let z = damping_ratio(restitution);
        let cn = 2.0 * z * kn.sqrt();
        let ct = match td {
            TangentialDamping::FromKt => 2.0 * z * kt.sqrt(),
            TangentialDamping::EqualNormal => cn,
            TangentialDamping::None => 0.0,
        };
        PairParams {
            kn,
            kt,
            cn,
            ct,
            mu: friction,
        }
    }

    /// Hertz–Mindlin pair from two materials (spec §1.3, LIGGGHTS formulas).
    pub fn hertz(a: &Material, b: &Material, restitution: f64, friction: f64) -> Self {
        let ys = effective_youngs(a, b);
        let gs = effective_shear(a, b);
        let l = restitution.max(1e-300).ln();
        let beta = l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt();
        let s56 = (5.0f64 / 6.0).sqrt();
        PairParams {
            kn: 4.0 / 3.0 * ys,
            kt: 8.0 * gs,
            cn: -2.0 * s56 * beta * (2.0 * ys).sqrt(),
            ct: -2.0 * s56 * beta * (8.0 * gs).sqrt(),
            mu: friction,
        }
    }
}

/// Y* = 1/((1−ν₁²)/Y₁ + (1−ν₂²)/Y₂).
pub fn effective_youngs(a: &Material, b: &Material) -> f64 {
    1.0 / ((1.0 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus
        + (1.0 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus)
}

/// G* = 1/(2(2−ν₁)(1+ν₁)/Y₁ + 2(2−ν₂)(1+ν₂)/Y₂).
pub fn effective_shear(a: &Material, b: &Material) -> f64 {
    1.0 / (2.0 * (2.0 - a.poisson_ratio) * (1.0 + a.poisson_ratio) / a.youngs_modulus
        + 2.0 * (2.0 - b.poisson_ratio) * (1.0 + b.poisson_ratio) / b.youngs_modulus)
}

/// Symmetric table of [`PairParams`] over `n` species.
#[derive(Clone, Debug, PartialEq)]
pub struct PairTable {
    n: usize,
    params: Vec<PairParams>,
}

impl PairTable {
    pub fn new(n: usize) -> Self {
        PairTable {
            n,
            params: vec![PairParams::default(); n * n],
        }
    }
    pub fn species(&self) -> usize {
        self.n
    }
    pub fn set(&mut self, a: usize, b: usize, p: PairParams) {
        self.params[a * self.n + b] = p;
        self.params[b * self.n + a] = p;
    }
    #[inline(always)]
    pub fn get(&self, a: usize, b: usize) -> &PairParams {
        &self.params[a * self.n + b]
    }
    /// Grow to `n` species, keeping existing entries.
    pub fn resize(&mut self, n: usize) {
        let mut t = PairTable::new(n);
        for a in 0..self.n.min(n) {
            for b in 0..self.n.min(n) {
                t.params[a * n + b] = self.params[a * self.n + b];
            }
        }
        *self = t;
    }
}

/// How the tangential spring follows the turning contact plane.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum SpringRotation {
    /// Increment, then drop the spring's normal component (LIGGGHTS/LAMMPS
    /// `tangential history`; the default, against which the engine was
    /// validated). The dropped component's energy leaves the spring without
    /// being counted anywhere (small per step; it accumulates where contacts
    /// turn a lot under large springs).
    #[default]
    Project,
    /// Turn the old spring into the new tangent plane keeping its length,
    /// then increment: the spring's energy changes only by the work of the
    /// relative motion, so energy balances close (the Kruyt study).
    Rotate,
}

/// Global switches of the contact model.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ContactOptions {
    pub law: LawKind,
    /// Clip the normal force at zero (no attraction); see the module doc.
    pub limit_force: bool,
    pub spring_rotation: SpringRotation,
}

impl Default for ContactOptions {
    fn default() -> Self {
        ContactOptions {
            law: LawKind::Linear,
            limit_force: false,
            spring_rotation: SpringRotation::Project,
        }
    }
}

/// Geometry and kinematics of one touching contact, prepared by the caller.
pub struct ContactInput<D: Dim> {
    /// Unit normal from partner to particle i.
    pub n: D::V,
    /// Overlap (> 0).
    pub delta: f64,
    /// Relative velocity of i with respect to the partner at the contact point.
    pub vc: D::V,
    /// Effective mass.
    pub mstar: f64,
    /// Effective radius (Hertz only).
    pub rstar: f64,
    /// Whether the contact slid at its last evaluation (false for a new
    /// one): which compiled copy of the law runs ([`contact_force`]), never
    /// the result.
    pub slid: bool,
}

/// Result of the kernel: the force on i, its tangential part, and flags.
pub struct ContactOutput<D: Dim> {
    pub force: D::V,
    pub ft: D::V,
    pub fn_mag: f64,
    pub sliding: bool,
    /// Frictional work of this step while sliding, μF_n |Δs_slip| with the
    /// slip |Δs_slip| = (|F_s| − μF_n)/k_t cut from the trial spring (J).
    pub friction: f64,
    /// Energy the dashpots took in this step, −(F_n − k_n δ) v_n Δt
    /// (+ γ_t |v_t|² Δt while sticking) (J).
    pub damping: f64,
    /// Normal tangent stiffness dF_n/dδ (N/m).
    pub stiffness: f64,
}

/// The contact kernel shared by particle–particle and particle–wall contacts.
/// Updates the tangential spring `xi` in place (LIGGGHTS order: increment,
/// then project onto the current tangent plane).
///
/// The law is compiled twice, for contacts that slid at their last
/// evaluation (`c.slid`) and for those that did not: the same operations,
/// in two copies whose Coulomb branches each expect their own outcome, and
/// the choice between them is made at the start, from a flag the caller
/// has at hand. Whether a contact slides is known only at the end of its
/// chain (sqrt(d²), 1/|d|, the spring, |F_s|²); in one shared copy that
/// late branch went either way with no pattern the predictor could learn,
/// and each misprediction threw away the following contacts' work already
/// under way (BENCHMARKS.md, session 19).
#[inline(always)]
pub fn contact_force<D: Dim, const HERTZ: bool>(
    p: &PairParams,
    opts: &ContactOptions,
    dt: f64,
    c: &ContactInput<D>,
    xi: &mut D::V,
) -> ContactOutput<D> {
    if c.slid {
        contact_law::<D, HERTZ, true>(p, opts, dt, c, xi)
    } else {
        contact_law::<D, HERTZ, false>(p, opts, dt, c, xi)
    }
}

/// Marks the way a branch of the law is not expected to go (a call the
/// two copies of [`contact_law`] make on opposite sides, so they stay two).
#[cold]
#[inline(never)]
fn unexpected() {}

/// [`contact_force`]'s law, its Coulomb branch expecting sliding (`SLID`)
/// or sticking.
#[inline(always)]
fn contact_law<D: Dim, const HERTZ: bool, const SLID: bool>(
    p: &PairParams,
    opts: &ContactOptions,
    dt: f64,
    c: &ContactInput<D>,
    xi: &mut D::V,
) -> ContactOutput<D> {
    let limit_force = opts.limit_force;
    let n = c.n;
    let vn = c.vc.dot(n);
    let vt = c.vc - n * vn;
    let (kn, kt, gn, gt) = if HERTZ {
        let s = (c.rstar * c.delta).sqrt();
        let sm = (s * c.mstar).sqrt();
        (p.kn * s, p.kt * s, p.cn * sm, p.ct * sm)
    } else {
        let sm = c.mstar.sqrt();
        (p.kn, p.kt, p.cn * sm, p.ct * sm)
    };
    let mut fnm = kn * c.delta - gn * vn;
    if limit_force && fnm < 0.0 {
        fnm = 0.0;
    }
    // tangential spring: increment, project (or turn, then increment)
    let mut s = match opts.spring_rotation {
        SpringRotation::Project => {
            let mut s = *xi + vt * dt;
            s -= n * s.dot(n);
            s
        }
        SpringRotation::Rotate => {
            let old2 = xi.norm2();
            let mut s = *xi - n * xi.dot(n);
            let new2 = s.norm2();
            if new2 > 0.0 {
                s = s * (old2 / new2).sqrt();
            }
            s + vt * dt
        }
    };
    let fs = s * (-kt);
    let fs2 = fs.norm2();
    let cap = p.mu * fnm.abs();
    let normal_damping = -(fnm - kn * c.delta) * vn * dt;
    let (ft, sliding, friction, damping) = if fs2 > cap * cap {
        if !SLID {
            unexpected();
        }
        let fsm = fs2.sqrt();
        let ft = fs * (cap / fsm);
        // work of the capped force over the slip |Δs| = (|F_s| − μF_n)/k_t
        let (spring, shed) = if kt > 0.0 {
            (ft * (-1.0 / kt), cap * (fsm - cap) / kt)
        } else {
            (D::V::zero(), 0.0)
        };
        s = spring;
        (ft, true, shed, normal_damping)
    } else {
        if SLID {
            unexpected();
        }
        (
            fs - vt * gt,
            false,
            0.0,
            normal_damping + gt * vt.norm2() * dt,
        )
    };
    *xi = s;
    ContactOutput {
        force: n * fnm + ft,
        ft,
        fn_mag: fnm,
        sliding,
        friction,
        damping,
        stiffness: if HERTZ { 1.5 * kn } else { kn },
    }
}

/// The contact law's result in each of four lanes (one contact per lane):
/// the open-world outputs of [`contact_force`].
#[derive(Copy, Clone)]
pub struct LawLanes<L> {
    pub force: L,
    /// The tangential part of `force`.
    pub ft: L,
    pub sliding: M4,
    pub spring: L,
}

/// The pair parameters of four contacts, one per lane.
#[derive(Copy, Clone)]
pub struct ParamLanes {
    pub kn: F4,
    pub kt: F4,
    pub cn: F4,
    pub ct: F4,
    pub mu: F4,
}

impl ParamLanes {
    #[inline(always)]
    pub fn of(p: &[PairParams; 4]) -> Self {
        let f = |g: fn(&PairParams) -> f64| F4::from_fn(|q| g(&p[q]));
        ParamLanes {
            kn: f(|p| p.kn),
            kt: f(|p| p.kt),
            cn: f(|p| p.cn),
            ct: f(|p| p.ct),
            mu: f(|p| p.mu),
        }
    }
}

/// [`contact_force`] on four contacts at once, one per lane, in 2D or 3D
/// (`L`: [`crate::lanes::V4`] or [`crate::lanes::V4x3`]); its open-world
/// outputs only (the force, whether it slides, the new spring `xi`). Every
/// lane does the scalar law's operations in its order, both sides of the
/// Coulomb branch computed and one kept, so each lane holds the bits the
/// scalar law gives (tests `lanes_and_scalar_shaped_kernels_give_the_same_bits`,
/// `pair_pass_is_the_serial_loop_for_any_thread_count`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn contact_force_lanes<const HERTZ: bool, L: LaneVector>(
    opts: &ContactOptions,
    dt: f64,
    p: &ParamLanes,
    n: L,
    delta: F4,
    vc: L,
    mstar: F4,
    rstar: F4,
    xi: L,
) -> LawLanes<L> {
    let dt4 = F4::splat(dt);
    let zero = F4::splat(0.0);
    let (kn0, kt0, cn, ct, mu) = (p.kn, p.kt, p.cn, p.ct, p.mu);
    let vn = vc.dot(n);
    let vt = vc - n.scale(vn);
    let (kn, kt, gn, gt) = if HERTZ {
        let s = (rstar * delta).sqrt();
        let sm = (s * mstar).sqrt();
        (kn0 * s, kt0 * s, cn * sm, ct * sm)
    } else {
        let sm = mstar.sqrt();
        (kn0, kt0, cn * sm, ct * sm)
    };
    let mut fnm = kn * delta - gn * vn;
    if opts.limit_force {
        fnm = F4::select(fnm.lt(zero), zero, fnm);
    }
    let s = match opts.spring_rotation {
        SpringRotation::Project => {
            let s = xi + vt.scale(dt4);
            s - n.scale(s.dot(n))
        }
        SpringRotation::Rotate => {
            let old2 = xi.norm2();
            let s = xi - n.scale(xi.dot(n));
            let new2 = s.norm2();
            let s = L::select(new2.gt(zero), s.scale((old2 / new2).sqrt()), s);
            s + vt.scale(dt4)
        }
    };
    let fs = s.scale(-kt);
    let fs2 = fs.norm2();
    let cap = mu * fnm.abs();
    let sliding = fs2.gt(cap * cap);
    let fsm = fs2.sqrt();
    let ft_slide = fs.scale(cap / fsm);
    let spring_slide = L::select(
        kt.gt(zero),
        ft_slide.scale(F4::splat(-1.0) / kt),
        L::default(),
    );
    let ft_stick = fs - vt.scale(gt);
    let ft = L::select(sliding, ft_slide, ft_stick);
    LawLanes {
        force: n.scale(fnm) + ft,
        ft,
        sliding,
        spring: L::select(sliding, spring_slide, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two compiled copies of the law ([`contact_force`]) give the
    /// same bits, sliding or not, whichever the hint: random contacts of
    /// both laws in 2D and 3D, with springs from nothing to far past the
    /// Coulomb cap, each run with `slid` false and true.
    #[test]
    fn the_law_gives_the_same_bits_whatever_the_hint() {
        use crate::math::{Dim2, Dim3};
        fn check<D: Dim, const HERTZ: bool>(rng: &mut crate::rng::Rng, p: &PairParams) {
            let (mut slides, mut sticks) = (0, 0);
            for _ in 0..2000 {
                let v = |rng: &mut crate::rng::Rng, s: f64| D::V::from_fn(|_| s * rng.normal());
                let n = v(rng, 1.0);
                let n = n * (1.0 / n.norm2().sqrt());
                let scale = 10f64.powf(rng.range(-9.0, -3.0));
                let xi0 = v(rng, scale);
                let mut c = ContactInput::<D> {
                    n,
                    delta: 1e-5 * (1.0 + rng.uniform()),
                    vc: v(rng, 0.1),
                    mstar: 5e-6,
                    rstar: 5e-4,
                    slid: false,
                };
                let opts = ContactOptions::default();
                let (mut a, mut b) = (xi0, xi0);
                let oa = contact_force::<D, HERTZ>(p, &opts, 1e-5, &c, &mut a);
                c.slid = true;
                let ob = contact_force::<D, HERTZ>(p, &opts, 1e-5, &c, &mut b);
                let bits = |x: D::V| (0..D::V::N).map(|k| x.get(k).to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(a), bits(b), "spring");
                assert_eq!(bits(oa.force), bits(ob.force), "force");
                assert_eq!(bits(oa.ft), bits(ob.ft), "tangential force");
                assert_eq!(oa.sliding, ob.sliding);
                for (x, y) in [
                    (oa.fn_mag, ob.fn_mag),
                    (oa.friction, ob.friction),
                    (oa.damping, ob.damping),
                    (oa.stiffness, ob.stiffness),
                ] {
                    assert_eq!(x.to_bits(), y.to_bits());
                }
                if oa.sliding {
                    slides += 1;
                } else {
                    sticks += 1;
                }
            }
            // both branches taken often
            assert!(
                slides > 200 && sticks > 200,
                "{slides} sliding, {sticks} sticking"
            );
        }
        let mut rng = crate::rng::Rng::new(19);
        let lin = PairParams::linear(1e3, 290.0, 0.71, 0.5, TangentialDamping::FromKt);
        let m = Material {
            density: 2500.0,
            youngs_modulus: 5e8,
            poisson_ratio: 0.3,
        };
        let hz = PairParams::hertz(&m, &m, 0.71, 0.5);
        check::<Dim3, false>(&mut rng, &lin);
        check::<Dim3, true>(&mut rng, &hz);
        check::<Dim2, false>(&mut rng, &lin);
        check::<Dim2, true>(&mut rng, &hz);
    }

    #[test]
    fn damping_ratio_table_of_spec() {
        // spec §1.2 table (4 digits)
        for (e, z) in [(0.71, 0.1084), (0.5, 0.2155), (0.1, 0.5912)] {
            assert!((damping_ratio(e) - z).abs() < 5e-5, "e={e}");
            assert!((restitution_of(damping_ratio(e)) - e).abs() < 1e-12);
        }
    }

    #[test]
    fn hertz_constants_of_spec_s2() {
        // spec §1.3: Y = 5e8, ν = 0.2 (both bodies): Y* = 2.604e8, G* = 5.787e7, β = −0.0335
        let m = Material {
            density: 3600.0,
            youngs_modulus: 5e8,
            poisson_ratio: 0.2,
        };
        assert!((effective_youngs(&m, &m) / 2.604e8 - 1.0).abs() < 2e-4);
        assert!((effective_shear(&m, &m) / 5.787e7 - 1.0).abs() < 2e-4);
        let p = PairParams::hertz(&m, &m, 0.9, 0.5);
        let beta = -p.cn / (2.0 * (5.0f64 / 6.0).sqrt() * (2.0 * effective_youngs(&m, &m)).sqrt());
        assert!((beta + 0.0335).abs() < 5e-5, "beta={beta}");
    }

    #[test]
    fn spring_rotation_keeps_the_spring_length_and_projection_drops_its_normal_part() {
        use crate::math::Dim2;
        use nalgebra::Vector2;
        let p = PairParams::linear(1000.0, 500.0, 0.5, 10.0, TangentialDamping::None);
        // the contact plane turned by 0.1 rad; no relative motion
        let a = 0.1f64;
        let c = ContactInput::<Dim2> {
            n: Vector2::new(a.cos(), a.sin()),
            delta: 1e-3,
            vc: Vector2::zeros(),
            mstar: 1.0,
            rstar: 0.0,
            slid: false,
        };
        let xi0 = Vector2::new(0.0, 1e-4);
        for (rot, len) in [
            (SpringRotation::Rotate, 1e-4),
            (SpringRotation::Project, 1e-4 * a.cos()),
        ] {
            let opts = ContactOptions {
                spring_rotation: rot,
                ..Default::default()
            };
            let mut xi = xi0;
            let out = contact_force::<Dim2, false>(&p, &opts, 1e-3, &c, &mut xi);
            assert!((xi.norm() - len).abs() < 1e-15, "{rot:?}: {}", xi.norm());
            assert!(
                Vector::dot(xi, c.n).abs() < 1e-18,
                "{rot:?}: in the tangent plane"
            );
            assert!(!out.sliding && out.friction == 0.0 && out.damping == 0.0);
        }
    }

    #[test]
    fn liggghts_hooke_bench_damping() {
        // bench/README: kn = 1090.8, m* = m/2 (r = 1 mm, ρ = 2500), e = 0.71 → γn = 1.6381e-2
        let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-9;
        let p = PairParams::linear(1090.8, 311.7, 0.71, 0.5, TangentialDamping::EqualNormal);
        let g = p.cn * (m / 2.0).sqrt();
        assert!((g / 1.6381e-2 - 1.0).abs() < 1e-4, "{g}");
        assert_eq!(p.cn, p.ct);
    }
}
