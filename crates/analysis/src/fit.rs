//! Least-squares fits.

use argmin::core::{CostFunction, Error as ArgminError, Executor, State};
use argmin::solver::brent::BrentOpt;

#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error("not enough data points ({0})")]
    TooFewPoints(usize),
    #[error("optimizer failed: {0}")]
    Optimizer(String),
}

/// Ordinary least squares y = a + b x.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LineFit {
    pub intercept: f64,
    pub slope: f64,
    pub slope_stderr: f64,
    pub r2: f64,
}

pub fn linear_fit(x: &[f64], y: &[f64]) -> Result<LineFit, FitError> {
    let n = x.len().min(y.len());
    if n < 3 {
        return Err(FitError::TooFewPoints(n));
    }
    let nf = n as f64;
    let mx = x[..n].iter().sum::<f64>() / nf;
    let my = y[..n].iter().sum::<f64>() / nf;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let (dx, dy) = (x[k] - mx, y[k] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let rss: f64 = (0..n)
        .map(|k| (y[k] - intercept - slope * x[k]).powi(2))
        .sum();
    let r2 = if syy > 0.0 { 1.0 - rss / syy } else { 1.0 };
    let slope_stderr = (rss / (nf - 2.0) / sxx).sqrt();
    Ok(LineFit {
        intercept,
        slope,
        slope_stderr,
        r2,
    })
}

/// Exponent β of y = a x^β from a linear fit of ln y against ln x (positive
/// x and y only); returns (β, its standard error, R²).
pub fn power_law_exponent(x: &[f64], y: &[f64]) -> Result<(f64, f64, f64), FitError> {
    let (lx, ly): (Vec<f64>, Vec<f64>) = x
        .iter()
        .zip(y)
        .filter(|(a, b)| **a > 0.0 && **b > 0.0)
        .map(|(a, b)| (a.ln(), b.ln()))
        .unzip();
    if lx.len() == 2 {
        // two points: exact slope, no error estimate
        let b = (ly[1] - ly[0]) / (lx[1] - lx[0]);
        return Ok((b, f64::NAN, 1.0));
    }
    let f = linear_fit(&lx, &ly)?;
    Ok((f.slope, f.slope_stderr, f.r2))
}

/// Result of a one-parameter nonlinear least-squares fit.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Fit1 {
    pub value: f64,
    /// Standard error from the curvature of the residual sum of squares.
    pub stderr: f64,
    /// Root-mean-square residual.
    pub rms: f64,
}

/// A scalar function as an argmin cost.
struct Scalar<F: Fn(f64) -> f64>(F);

impl<F: Fn(f64) -> f64> CostFunction for Scalar<F> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, p: &f64) -> Result<f64, ArgminError> {
        Ok((self.0)(*p))
    }
}

/// The minimiser of `f` on `[lo, hi]` (argmin's Brent).
pub fn minimise(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> Result<f64, FitError> {
    let solver = BrentOpt::new(lo, hi).set_tolerance(1e-12, 1e-14);
    let res = Executor::new(Scalar(f), solver)
        .configure(|s| s.max_iters(500))
        .run()
        .map_err(|e| FitError::Optimizer(e.to_string()))?;
    res.state()
        .get_best_param()
        .copied()
        .ok_or_else(|| FitError::Optimizer("no parameter".into()))
}

/// Fit `y ≈ model(x, p)` for one parameter `p` in `[lo, hi]` with argmin's
/// Brent minimiser on the residual sum of squares.
pub fn fit_one_parameter(
    model: impl Fn(f64, f64) -> f64,
    x: &[f64],
    y: &[f64],
    lo: f64,
    hi: f64,
) -> Result<Fit1, FitError> {
    let n = x.len().min(y.len());
    if n < 2 {
        return Err(FitError::TooFewPoints(n));
    }
    let (x, y) = (&x[..n], &y[..n]);
    let p = minimise(
        |p| {
            x.iter()
                .zip(y)
                .map(|(&x, &y)| (y - model(x, p)).powi(2))
                .sum()
        },
        lo,
        hi,
    )?;
    let rss: f64 = (0..n).map(|k| (y[k] - model(x[k], p)).powi(2)).sum();
    // Gauss–Newton variance: σ² / Σ (∂f/∂p)²
    let h = (p.abs() * 1e-6).max(1e-12);
    let jj: f64 = (0..n)
        .map(|k| ((model(x[k], p + h) - model(x[k], p - h)) / (2.0 * h)).powi(2))
        .sum();
    let dof = (n as f64 - 1.0).max(1.0);
    let stderr = if jj > 0.0 {
        (rss / dof / jj).sqrt()
    } else {
        f64::NAN
    };
    Ok(Fit1 {
        value: p,
        stderr,
        rms: (rss / n as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_fit_recovers_exact_line() {
        let x: Vec<f64> = (0..10).map(|k| k as f64).collect();
        let y: Vec<f64> = x.iter().map(|x| 2.0 - 0.5 * x).collect();
        let f = linear_fit(&x, &y).unwrap();
        assert!(
            (f.slope + 0.5).abs() < 1e-12
                && (f.intercept - 2.0).abs() < 1e-12
                && (f.r2 - 1.0).abs() < 1e-12
        );
    }

    #[test]
    fn power_law_exponent_of_exact_and_two_point_data() {
        let x = [1.0, 2.0, 3.0, 5.0];
        let y: Vec<f64> = x.iter().map(|x: &f64| 3.0 * x.powf(1.3)).collect();
        let (b, _, r2) = power_law_exponent(&x, &y).unwrap();
        assert!((b - 1.3).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        let (b, _, _) = power_law_exponent(&[2.0, 8.0], &[1.0, 4.0]).unwrap();
        assert!((b - 1.0).abs() < 1e-12);
    }

    #[test]
    fn one_parameter_fit_recovers_exponential_rate() {
        // M = 1 − exp(−S n) with S = 0.3 and a small deterministic perturbation
        let n: Vec<f64> = (0..=40).map(|k| k as f64).collect();
        let y: Vec<f64> = n
            .iter()
            .enumerate()
            .map(|(k, n)| 1.0 - (-0.3 * n).exp() + 1e-3 * ((k * 7 % 5) as f64 - 2.0))
            .collect();
        let f = fit_one_parameter(|n, s| 1.0 - (-s * n).exp(), &n, &y, 1e-4, 5.0).unwrap();
        assert!((f.value - 0.3).abs() < 3e-3, "{f:?}");
        assert!(f.stderr > 0.0 && f.stderr < 0.01, "{f:?}");
        assert!(f.rms < 2e-3);
    }
}
