//! Running a world for a duration with periodic output.

use crate::error::DemError;
use crate::math::Dim;
use crate::sink::Sink;
use crate::world::World;

/// What to run and how often to write.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RunPlan {
    /// Simulated time (s).
    pub duration: f64,
    /// Frame interval (s); frames are written at step 0 and every
    /// `round(frames_every/dt)` steps.
    pub frames_every: Option<f64>,
    /// Contact-snapshot interval (s), same rounding.
    pub contacts_every: Option<f64>,
}

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RunStats {
    pub steps: u64,
    pub frames: u64,
    pub contact_snapshots: u64,
}

fn every(interval: Option<f64>, dt: f64) -> Option<u64> {
    interval.map(|e| ((e / dt).round() as u64).max(1))
}

/// Run `world` for `plan.duration`, calling `progress(fraction)` now and then.
pub fn run<D: Dim>(
    world: &mut World<D>,
    plan: &RunPlan,
    sink: &mut dyn Sink,
    progress: &mut dyn FnMut(f64),
) -> Result<RunStats, DemError> {
    world.check_time_step()?;
    let dt = world.dt();
    let steps = (plan.duration / dt).round() as u64;
    let fe = every(plan.frames_every, dt);
    let ce = every(plan.contacts_every, dt);
    let mut stats = RunStats {
        steps,
        frames: 0,
        contact_snapshots: 0,
    };
    let report = (steps / 200).max(1);
    for s in 0..=steps {
        // pair forces are only stored for the evaluations a snapshot reads
        world.set_record_contacts(ce.is_some_and(|e| s % e == 0));
        if s > 0 {
            world.step()?;
        } else {
            world.prepare()?;
        }
        if fe.is_some_and(|e| s % e == 0) {
            sink.frame(world.time(), world.steps(), &world.particles())?;
            stats.frames += 1;
        }
        if ce.is_some_and(|e| s % e == 0) {
            sink.contacts(world.time(), world.steps(), &world.contacts())?;
            stats.contact_snapshots += 1;
        }
        if s % report == 0 {
            progress(s as f64 / steps.max(1) as f64);
        }
    }
    progress(1.0);
    world.set_record_contacts(true);
    Ok(stats)
}
