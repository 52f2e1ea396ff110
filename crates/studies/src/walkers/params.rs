//! The random walkers' parameters, declared once.

use contract::param::{float, int};

contract::parameters! {
    /// Parameters of one walker run (a synthetic study: every value is ours).
    pub struct WalkerParams {
        walkers: u64 = int(4000).min(1.0).choice("number of walkers"),
        D: f64 = float(1.0e-3).unit("m^2/s").min(0.0).choice("true diffusion coefficient"),
        dt: f64 = float(0.01).unit("s").min(0.0).choice("time step"),
        steps: u64 = int(200).min(1.0).choice("steps"),
        frame_every: u64 = int(10).min(1.0).choice("steps between frames"),
    }
}
