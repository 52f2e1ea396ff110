//! Diffusion coefficients from displacements.

use crate::fit::{Fit1, FitError, fit_one_parameter, linear_fit};

/// Mean squared displacement (per axis summed over `dim` axes) of positions
/// `x` (N × dim, row-major) from `x0`.
pub fn msd(x0: &[f64], x: &[f64]) -> f64 {
    let n = x0.len().min(x.len());
    if n == 0 {
        return 0.0;
    }
    x0.iter().zip(x).map(|(a, b)| (b - a).powi(2)).sum::<f64>()
}

/// D from MSD(t) = 2 d D t: (a) linear regression slope / 2d, and (b) an
/// argmin one-parameter fit of the same law through the origin.
pub struct DiffusionFit {
    pub d_linear: f64,
    pub d_linear_stderr: f64,
    pub d_fit: Fit1,
}

pub fn fit_msd(t: &[f64], msd: &[f64], dim: usize, d_max: f64) -> Result<DiffusionFit, FitError> {
    let lf = linear_fit(t, msd)?;
    let k = 2.0 * dim as f64;
    let f = fit_one_parameter(|t, d| k * d * t, t, msd, 0.0, d_max)?;
    Ok(DiffusionFit {
        d_linear: lf.slope / k,
        d_linear_stderr: lf.slope_stderr / k,
        d_fit: f,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_msd_line_gives_d() {
        let t: Vec<f64> = (1..50).map(|k| k as f64 * 0.1).collect();
        let m: Vec<f64> = t.iter().map(|t| 2.0 * 3.0 * 0.02 * t).collect();
        let f = fit_msd(&t, &m, 3, 1.0).unwrap();
        assert!((f.d_linear - 0.02).abs() < 1e-12);
        assert!((f.d_fit.value - 0.02).abs() < 1e-8, "{}", f.d_fit.value);
    }
}
