//! The tensor method (spec C.3, D.2) against analytic distributions:
//! harmonic contact, force and branch distributions give their exact
//! anisotropies (cross terms included), the stress–force–fabric relation is
//! an identity for equal branch lengths, signed anisotropies appear in the
//! stress frame, partials add up, a hexagonal lattice has the analytic stress.

use analysis::fabric::{Contact2, FabricError, fabric_2d};
use std::f64::consts::PI;

/// Angles whose distribution is P(φ) = (1/π)[1 + a cos 2φ] on [0, π): the
/// quantiles (k + ½)/N of its CDF (Newton), so averages over them are the
/// midpoint rule of the exact integrals (spectrally accurate).
fn harmonic_angles(n: usize, a: f64) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let u = (k as f64 + 0.5) / n as f64;
            let mut x = PI * u;
            for _ in 0..60 {
                let f = (x + 0.5 * a * (2.0 * x).sin()) / PI - u;
                let df = (1.0 + a * (2.0 * x).cos()) / PI;
                x -= f / df;
            }
            x
        })
        .collect()
}

fn rot(v: [f64; 2], b: f64) -> [f64; 2] {
    let (s, c) = b.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// Contacts at angles θ = φ + θ₀ with P(φ) harmonic (a), f_n = f₀(1 + a_n cos 2φ),
/// f_t = −a_t f₀ sin 2φ (Kruyt's form), branch ℓ₀(1 − b cos 2φ) along n.
fn harmonic_packing(n: usize, a: f64, a_n: f64, a_t: f64, b: f64, theta0: f64) -> Vec<Contact2> {
    harmonic_angles(n, a)
        .into_iter()
        .map(|phi| {
            let th = phi + theta0;
            let nn = [th.cos(), th.sin()];
            let t = [-nn[1], nn[0]];
            let (f0, l0) = (2.0, 0.01);
            let fnn = f0 * (1.0 + a_n * (2.0 * phi).cos());
            let ft = -a_t * f0 * (2.0 * phi).sin();
            let l = l0 * (1.0 - b * (2.0 * phi).cos());
            Contact2 {
                normal: nn,
                branch: [l * nn[0], l * nn[1]],
                force: [fnn * nn[0] + ft * t[0], fnn * nn[1] + ft * t[1]],
                kind: 0,
            }
        })
        .collect()
}

#[test]
fn harmonic_distributions_give_their_exact_anisotropies() {
    let (a, a_n, a_t) = (0.3, 0.2, 0.08);
    for theta0 in [0.0, 0.4, -1.1] {
        let cs = harmonic_packing(4000, a, a_n, a_t, 0.0, theta0);
        let f = fabric_2d(&cs, 1.0, 1).unwrap();
        // exact values of the (A2) definitions for these distributions
        let w = 1.0 + a * a_n / 2.0;
        let want_fn = (a + a_n) / w - a;
        let want_ft = a_t / w;
        let tol = 1e-10;
        assert!((f.total.a_c - a).abs() < tol, "{:?}", f.total);
        assert!((f.total.a_fn - want_fn).abs() < tol, "{:?}", f.total);
        assert!((f.total.a_ft - want_ft).abs() < tol, "{:?}", f.total);
        assert!(f.total.a_ln.abs() < tol && f.total.a_lt.abs() < tol);
        // Kruyt's f̄_t = −a_t f₀ sin 2(θ−θ₀) with t = n rotated by +90°: a_ft > 0
        assert!(f.total.a_ft > 0.0);
        // the major stress direction is θ₀ (mod π)
        let dth = (f.theta_sigma - theta0).rem_euclid(PI);
        assert!(dth.min(PI - dth) < 1e-10, "{} vs {theta0}", f.theta_sigma);
        // equal branch lengths along n: q/p = ½(a_c + a_fn + a_ft) is an identity
        assert!(
            (f.q / f.p - f.total.half_sum()).abs() < 1e-12,
            "{} vs {}",
            f.q / f.p,
            f.total.half_sum()
        );
        // tr F = 1, tr χ^f = ⟨f_n⟩
        assert!((f.fabric.trace() - 1.0).abs() < 1e-12);
        assert!((f.chi_fn.trace() + f.chi_ft.trace() - 2.0 * w).abs() < 1e-9);
    }
}

#[test]
fn anisotropies_do_not_depend_on_the_frame() {
    let cs = harmonic_packing(2000, 0.25, 0.15, 0.05, 0.1, 0.3);
    let f = fabric_2d(&cs, 2.0, 1).unwrap();
    for beta in [0.7, 2.0, -0.4] {
        let r: Vec<Contact2> = cs
            .iter()
            .map(|c| Contact2 {
                normal: rot(c.normal, beta),
                branch: rot(c.branch, beta),
                force: rot(c.force, beta),
                kind: c.kind,
            })
            .collect();
        let g = fabric_2d(&r, 2.0, 1).unwrap();
        for (x, y) in [
            (f.total.a_c, g.total.a_c),
            (f.total.a_ln, g.total.a_ln),
            (f.total.a_lt, g.total.a_lt),
            (f.total.a_fn, g.total.a_fn),
            (f.total.a_ft, g.total.a_ft),
            (f.p, g.p),
            (f.q, g.q),
        ] {
            assert!(
                (x - y).abs() < 1e-12 * (1.0 + x.abs()),
                "{x} {y} at β = {beta}"
            );
        }
        let d = (g.theta_sigma - f.theta_sigma - beta).rem_euclid(PI);
        assert!(d.min(PI - d) < 1e-10);
    }
}

#[test]
fn a_signed_branch_anisotropy_appears_in_the_stress_frame() {
    // uniform contacts, normal forces stronger along θ₀, branches shorter
    // there: the stress's major axis is θ₀ (a_n > b) and a_ln = −b < 0, which
    // each tensor's own sorted eigenvalues could never show
    let b = 0.1;
    let cs = harmonic_packing(3000, 0.0, 0.3, 0.0, b, 0.2);
    let f = fabric_2d(&cs, 1.0, 1).unwrap();
    assert!((f.total.a_ln + b).abs() < 1e-10, "{:?}", f.total);
    assert!(f.total.a_c.abs() < 1e-10);
}

#[test]
fn partial_anisotropies_and_stresses_add_up_to_the_totals() {
    let mut cs = harmonic_packing(3001, 0.2, 0.25, 0.1, 0.05, 0.6);
    // types by a fixed pattern, with branches off the normal for some (rcr)
    for (k, c) in cs.iter_mut().enumerate() {
        c.kind = (k * 7 + k / 5) % 3;
        if c.kind == 2 {
            let t = [-c.normal[1], c.normal[0]];
            c.branch[0] += 0.002 * t[0];
            c.branch[1] += 0.002 * t[1];
        }
    }
    let f = fabric_2d(&cs, 0.5, 3).unwrap();
    let s = f.partial.iter().fold([0.0; 5], |a, p| {
        [
            a[0] + p.a_c,
            a[1] + p.a_ln,
            a[2] + p.a_lt,
            a[3] + p.a_fn,
            a[4] + p.a_ft,
        ]
    });
    let t = f.total;
    for (x, y) in s.iter().zip([t.a_c, t.a_ln, t.a_lt, t.a_fn, t.a_ft]) {
        assert!((x - y).abs() < 1e-12, "{s:?} vs {t:?}");
    }
    assert!(t.a_lt.abs() > 1e-4, "branches off the normal give a_lt ≠ 0");
    assert!((f.partial_q.iter().sum::<f64>() - f.q).abs() < 1e-12 * f.p);
    assert!((f.fraction.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let sx: f64 = f.partial_stress.iter().map(|p| p.xx).sum();
    assert!((sx - f.stress.xx).abs() < 1e-12 * f.p);
    // a type without contacts contributes nothing
    let f4 = fabric_2d(&cs, 0.5, 4).unwrap();
    assert_eq!(f4.partial[3], Default::default());
    assert_eq!(f4.fraction[3], 0.0);
}

#[test]
fn a_hexagonal_lattice_has_the_analytic_stress() {
    // disks of radius r on a triangular lattice, every contact pressed with
    // force F: per particle (area 2√3 r²) three contacts, at 0°, 60°, 120°;
    // σ = (1/A) Σ F·2r n⊗n is isotropic with p = √3 F / (2 r)
    let (r, force) = (0.003, 5.0);
    let cs: Vec<Contact2> = (0..3)
        .map(|k| {
            let th = k as f64 * PI / 3.0;
            let n = [th.cos(), th.sin()];
            Contact2 {
                normal: n,
                branch: [2.0 * r * n[0], 2.0 * r * n[1]],
                force: [force * n[0], force * n[1]],
                kind: 0,
            }
        })
        .collect();
    let f = fabric_2d(&cs, 2.0 * 3f64.sqrt() * r * r, 1).unwrap();
    let p = 3f64.sqrt() * force / (2.0 * r);
    assert!((f.p / p - 1.0).abs() < 1e-13, "{} vs {p}", f.p);
    assert!(f.q.abs() < 1e-12 * p);
    assert!(f.total.a_c.abs() < 1e-12);
}

#[test]
fn bad_input_is_an_error() {
    let c = Contact2 {
        normal: [1.0, 0.0],
        branch: [0.01, 0.0],
        force: [1.0, 0.0],
        kind: 0,
    };
    assert_eq!(fabric_2d(&[], 1.0, 1).unwrap_err(), FabricError::NoContacts);
    assert_eq!(fabric_2d(&[c], 0.0, 1).unwrap_err(), FabricError::Area(0.0));
    assert!(matches!(
        fabric_2d(&[Contact2 { kind: 2, ..c }], 1.0, 2).unwrap_err(),
        FabricError::Kind { kind: 2, .. }
    ));
    assert_eq!(
        fabric_2d(
            &[Contact2 {
                normal: [1.0, 1.0],
                ..c
            }],
            1.0,
            1
        )
        .unwrap_err(),
        FabricError::Normal(0)
    );
    assert!(matches!(
        fabric_2d(
            &[Contact2 {
                force: [-1.0, 0.0],
                ..c
            }],
            1.0,
            1
        )
        .unwrap_err(),
        FabricError::NotCompressive(_)
    ));
}

#[test]
fn harmonic_fits_agree_with_the_forms_and_with_the_tensor_method() {
    use analysis::fabric::harmonic_fits_2d;
    let (a, a_n, a_t, b) = (0.3, 0.2, 0.08, 0.05);
    for theta0 in [0.0, 0.4, 2.9] {
        let cs = harmonic_packing(36_000, a, a_n, a_t, b, theta0);
        let f = fabric_2d(&cs, 1.0, 1).unwrap();
        let h = harmonic_fits_2d(&cs, 36, f.theta_sigma).unwrap();
        // the fitted forms are those the contacts were drawn from: density,
        // normal force and branch exactly harmonic, f_t = −a_t f₀ sin 2(θ−θ₀)
        // relative to the mean normal force f₀ (bins are equal in count of
        // contacts only on average, so the tolerance is the binning's)
        let d = |x: f64, y: f64| {
            let e = (x - y).rem_euclid(PI);
            e.min(PI - e)
        };
        assert!((h.a_c.a - a).abs() < 2e-3, "{:?}", h.a_c);
        assert!(d(h.a_c.theta, theta0) < 1e-3, "{:?}", h.a_c);
        assert!((h.a_fn.a - a_n).abs() < 2e-3, "{:?}", h.a_fn);
        assert!((h.a_ft.a - a_t).abs() < 2e-3, "{:?}", h.a_ft);
        assert!(d(h.a_ft.theta, theta0) < 1e-2, "{:?}", h.a_ft);
        // branches shorter along θ₀: a_ln = b with its direction turned by π/2,
        // and signed −b along the stress frame
        assert!((h.a_ln.a - b).abs() < 2e-3, "{:?}", h.a_ln);
        assert!((h.a_ln.along_sigma + b).abs() < 2e-3, "{:?}", h.a_ln);
        assert!(h.a_lt.a < 1e-9);
        // the residuals are the binning's: counts per bin of a quantile set,
        // and bin means that weight f_n by the density within the bin
        assert!(h.a_c.rms < 1e-3 && h.a_fn.rms < 1e-4, "{h:?}");
        // both methods agree to first order (the tensor method's values
        // carry the cross terms a·a_n/2)
        for (fit, tensor) in [
            (h.a_c.along_sigma, f.total.a_c),
            (h.a_fn.along_sigma, f.total.a_fn),
            (h.a_ft.along_sigma, f.total.a_ft),
            (h.a_ln.along_sigma, f.total.a_ln),
        ] {
            assert!((fit - tensor).abs() < 0.02, "fit {fit} tensor {tensor}");
        }
        assert!(h.a_ft.along_sigma > 0.0);
    }
}
