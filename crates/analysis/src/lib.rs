//! `analysis` — pure functions on particle data (no engine, no pipeline):
//! curve fits through argmin, diffusion coefficients from displacements,
//! kiln mixing measures, the stirrer's measures (`stirrer`: Γ, τ_mix, MSD,
//! VACF), the tensor method for 2D contact stress,
//! fabric and force anisotropies (`fabric`, shared by the Kruyt and Azéma
//! studies), and the summary of biaxial tests with the Horne and Bishop
//! friction correlations (`biaxial`).

/// Fingerprint of this crate's source (comments and layout excluded), for cache keys.
pub const CODE_FINGERPRINT: &str = env!("CODE_FINGERPRINT");
/// The compiler and the locked versions of the registry crates this crate links
/// (`rustc 1.95.0 (…);nalgebra 0.34.2;…`), for cache keys.
pub const CODE_LINKED: &str = env!("CODE_LINKED");

pub mod biaxial;
pub mod diffusion;
pub mod fabric;
pub mod fit;
pub mod mixing;
pub mod stirrer;

pub use fit::{Fit1, FitError, LineFit, fit_one_parameter, linear_fit, power_law_exponent};
