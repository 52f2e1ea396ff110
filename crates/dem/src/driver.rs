//! The one simulation driver: steps a world, fires observers on their own
//! schedules, and stops after a number of steps or when a condition holds.
//!
//! Every loop over time steps in the workspace runs through [`Driver::run`]
//! (`repro sim` via [`run`], settling, the reference drum, the kiln study), so
//! step 0, contact recording and wall motion are handled one way:
//!
//! - step 0 is the state before the first step: the driver calls
//!   [`World::prepare`] (neighbour list and forces of the initial state) and
//!   fires every observer, since 0 is a multiple of every interval; steps
//!   1, 2, … each call [`World::step`], which advances the walls first;
//! - after each step the observers that are due fire in the order they were
//!   added; an observer may read the per-particle "touched since last
//!   cleared" flags ([`Sample::take_touched`]) to see contacts that began and
//!   ended between its samples;
//! - pair forces are recorded only for the evaluations that an observer with
//!   [`Observer::needs_contacts`] reads (with no such observer the world's
//!   own [`World::set_record_contacts`] setting holds);
//! - a stop condition is checked after the observers at every multiple of
//!   its interval (not at step 0).
//!
//! - with a [`Checkpointer`] ([`Driver::checkpoints`]), after the observers
//!   and the stop condition of a step that is not the last, the driver asks
//!   whether a checkpoint is due and, if so, collects every observer's state
//!   ([`Observer::checkpoint`]) and the sink's ([`Sink::checkpoint`]) and
//!   hands them with the world to the checkpointer; a run restored from one
//!   ([`World::restore_state`], the observers' own restore, then
//!   [`Driver::resume_after`]) goes on with the next step, bitwise as if it
//!   had not stopped.
//!
//! Studies implement [`Observer`] for what they measure; they do not write
//! step loops.

use crate::checkpoint::Checkpointer;
use crate::error::DemError;
use crate::math::Dim;
use crate::sink::{Sink, SinkError};
use crate::world::World;

/// The driver asks its [`Checkpointer`] whether a checkpoint is due only at
/// run steps that are multiples of this (a due check may read a clock).
pub const CHECKPOINT_POLL: u64 = 64;

/// When an observer fires, in steps counted from the start of the run.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Schedule {
    every: u64,
    /// 0: never restart.
    restart: u64,
}

impl Schedule {
    /// At steps 0, k, 2k, … (k = 0 counts as 1).
    pub fn every(k: u64) -> Self {
        Schedule {
            every: k.max(1),
            restart: 0,
        }
    }

    /// Count the interval again from every multiple of `period`: with
    /// `every(k).restarting_every(p)` an observer fires at the steps j·p + i·k
    /// (i·k < p) and at every j·p, e.g. k steps apart within frames of p
    /// steps and at the end of each frame.
    pub fn restarting_every(self, period: u64) -> Self {
        Schedule {
            restart: period,
            ..self
        }
    }

    /// Does it fire at step `s` of the run?
    pub fn due(&self, s: u64) -> bool {
        let s = if self.restart > 0 {
            s % self.restart
        } else {
            s
        };
        s % self.every == 0
    }
}

/// What a study measures during a run.
pub trait Observer<D: Dim> {
    fn schedule(&self) -> Schedule;
    /// Reads [`World::contacts`]: the driver records the pair forces of the
    /// evaluations at which this observer fires.
    fn needs_contacts(&self) -> bool {
        false
    }
    fn observe(&mut self, at: &mut Sample<'_, D>) -> Result<(), SinkError>;
    /// The observer's state for a checkpoint: its accumulators and counters;
    /// an observer that writes files closes what it has written so far into
    /// a part that survives a kill (see `store::TableWriter::checkpoint`).
    /// The observer's owner restores it before resuming. Default: an
    /// observer without state.
    fn checkpoint(&mut self) -> Result<Vec<u8>, SinkError> {
        Ok(vec![])
    }
}

/// The world as an observer sees it: read-only, except for the touched
/// flags, plus the run's step and the driver's sink.
pub struct Sample<'s, D: Dim> {
    world: &'s mut World<D>,
    step: u64,
    sink: Option<&'s mut dyn Sink>,
}

impl<D: Dim> Sample<'_, D> {
    /// Step of the run (0 = before the first step); [`World::steps`] counts
    /// the world's steps since its creation.
    pub fn step(&self) -> u64 {
        self.step
    }
    pub fn world(&self) -> &World<D> {
        self.world
    }
    /// The driver's output ([`Driver::sink`]), if it has one.
    pub fn sink(&mut self) -> Option<&mut dyn Sink> {
        match &mut self.sink {
            Some(s) => Some(&mut **s),
            None => None,
        }
    }
    /// Which particles (id order) touched something since the flags were
    /// last cleared; clears them.
    pub fn take_touched(&mut self) -> Vec<bool> {
        self.world.take_touched()
    }
    pub fn clear_touched(&mut self) {
        self.world.clear_touched()
    }
}

impl<D: Dim> std::ops::Deref for Sample<'_, D> {
    type Target = World<D>;
    fn deref(&self) -> &World<D> {
        self.world
    }
}

/// How a run ended.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Outcome {
    /// Steps made.
    pub steps: u64,
    /// The stop condition ended it (rather than the step count).
    pub stopped: bool,
}

type StopFn<'a, D> = Box<dyn FnMut(&World<D>) -> bool + 'a>;

/// Observers, an optional sink, stop condition and progress callback for
/// runs of a world.
pub struct Driver<'a, D: Dim> {
    observers: Vec<&'a mut dyn Observer<D>>,
    sink: Option<&'a mut dyn Sink>,
    stop: Option<(Schedule, StopFn<'a, D>)>,
    progress: Option<&'a mut dyn FnMut(f64)>,
    checkpoints: Option<&'a mut dyn Checkpointer<D>>,
    resume: Option<u64>,
}

impl<D: Dim> Default for Driver<'_, D> {
    fn default() -> Self {
        Self::new()
    }
}

impl<'a, D: Dim> Driver<'a, D> {
    pub fn new() -> Self {
        Driver {
            observers: vec![],
            sink: None,
            stop: None,
            progress: None,
            checkpoints: None,
            resume: None,
        }
    }

    /// Take checkpoints when `c` says one is due (see the module notes).
    pub fn checkpoints(mut self, c: &'a mut dyn Checkpointer<D>) -> Self {
        self.checkpoints = Some(c);
        self
    }

    /// Go on from a checkpoint taken after step `step` of this run: the world
    /// and the observers have been restored from it, so the run starts with
    /// step `step + 1` (no step-0 preparation, no observers at `step`).
    pub fn resume_after(mut self, step: u64) -> Self {
        self.resume = Some(step);
        self
    }

    /// Add an observer; observers due at the same step fire in this order.
    pub fn observe(mut self, o: &'a mut dyn Observer<D>) -> Self {
        self.observers.push(o);
        self
    }

    /// Where [`Frames`] and [`Contacts`] write.
    pub fn sink(mut self, s: &'a mut dyn Sink) -> Self {
        self.sink = Some(s);
        self
    }

    /// Stop after a step that is a multiple of `every` when `stop(world)` holds.
    pub fn stop_when(mut self, every: u64, stop: impl FnMut(&World<D>) -> bool + 'a) -> Self {
        self.stop = Some((Schedule::every(every), Box::new(stop)));
        self
    }

    /// Called with the fraction done about 200 times in a run of known
    /// length (at step 0 and every steps/200), and with 1.0 at the end.
    pub fn progress(mut self, p: &'a mut dyn FnMut(f64)) -> Self {
        self.progress = Some(p);
        self
    }

    /// Run `steps` steps (`None`: until the stop condition holds). The time
    /// step is checked first ([`World::check_time_step`]).
    pub fn run(&mut self, w: &mut World<D>, steps: Option<u64>) -> Result<Outcome, DemError> {
        w.check_time_step()?;
        if steps.is_none() && self.stop.is_none() {
            return Err(DemError::Setup(
                "a run without a step count needs a stop condition".into(),
            ));
        }
        let manage = self.observers.iter().any(|o| o.needs_contacts());
        let recording = w.records_contacts();
        let out = self.steps(w, steps, manage);
        if manage {
            w.set_record_contacts(recording);
        }
        out
    }

    fn steps(
        &mut self,
        w: &mut World<D>,
        steps: Option<u64>,
        manage: bool,
    ) -> Result<Outcome, DemError> {
        let report = steps.map(|n| (n / 200).max(1));
        let mut s = self.resume.map_or(0, |k| k + 1);
        if let (Some(n), Some(r)) = (steps, self.resume)
            && r >= n
        {
            return Err(DemError::Setup(format!(
                "a checkpoint after step {r} of a run of {n} steps cannot be resumed"
            )));
        }
        let stopped = loop {
            if manage {
                let read = self
                    .observers
                    .iter()
                    .any(|o| o.needs_contacts() && o.schedule().due(s));
                w.set_record_contacts(read);
            }
            if s == 0 {
                w.prepare()?;
            } else {
                w.step()?;
            }
            for o in self.observers.iter_mut() {
                if o.schedule().due(s) {
                    let mut at = Sample {
                        world: &mut *w,
                        step: s,
                        sink: self.sink.as_deref_mut().map(|k| k as &mut dyn Sink),
                    };
                    o.observe(&mut at)?;
                }
            }
            if let (Some(n), Some(r), Some(p)) = (steps, report, self.progress.as_deref_mut())
                && s.is_multiple_of(r)
            {
                p(s as f64 / n.max(1) as f64);
            }
            if s > 0
                && let Some((every, stop)) = self.stop.as_mut()
                && every.due(s)
                && stop(w)
            {
                break true;
            }
            if Some(s) == steps {
                break false;
            }
            if let Some(ck) = self.checkpoints.as_deref_mut()
                && s.is_multiple_of(CHECKPOINT_POLL)
                && ck.due(s)
            {
                let mut states = Vec::with_capacity(self.observers.len() + 1);
                for o in self.observers.iter_mut() {
                    states.push(o.checkpoint()?);
                }
                if let Some(k) = self.sink.as_deref_mut() {
                    states.push(k.checkpoint()?);
                }
                ck.save(w, s, states)?;
                if ck.stop_now() {
                    return Err(DemError::Interrupted { step: s });
                }
            }
            s += 1;
        };
        if let Some(p) = self.progress.as_deref_mut() {
            p(1.0);
        }
        Ok(Outcome { steps: s, stopped })
    }
}

/// Frames into the driver's sink every `every` steps.
#[derive(Clone, Debug)]
pub struct Frames {
    pub every: u64,
    /// Frames written so far.
    pub written: u64,
}

impl Frames {
    pub fn every(every: u64) -> Self {
        Frames { every, written: 0 }
    }
}

impl<D: Dim> Observer<D> for Frames {
    fn schedule(&self) -> Schedule {
        Schedule::every(self.every)
    }
    fn observe(&mut self, at: &mut Sample<'_, D>) -> Result<(), SinkError> {
        let (t, step, ps) = (at.time(), at.steps(), at.particles());
        at.sink()
            .ok_or("frames need the driver's sink")?
            .frame(t, step, &ps)?;
        self.written += 1;
        Ok(())
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, SinkError> {
        Ok(self.written.to_le_bytes().to_vec())
    }
}

/// Restore the written count of [`Frames`] or [`Contacts`] from its checkpoint.
fn written_from(b: &[u8]) -> Result<u64, crate::checkpoint::CheckpointError> {
    let mut d = crate::checkpoint::Decoder::new(b);
    let n = d.u64("an observer's count")?;
    d.finish("an observer's count")?;
    Ok(n)
}

impl Frames {
    pub fn restore(&mut self, b: &[u8]) -> Result<(), crate::checkpoint::CheckpointError> {
        self.written = written_from(b)?;
        Ok(())
    }
}

impl Contacts {
    pub fn restore(&mut self, b: &[u8]) -> Result<(), crate::checkpoint::CheckpointError> {
        self.written = written_from(b)?;
        Ok(())
    }
}

/// Contact snapshots into the driver's sink every `every` steps.
#[derive(Clone, Debug)]
pub struct Contacts {
    pub every: u64,
    /// Snapshots written so far.
    pub written: u64,
}

impl Contacts {
    pub fn every(every: u64) -> Self {
        Contacts { every, written: 0 }
    }
}

impl<D: Dim> Observer<D> for Contacts {
    fn schedule(&self) -> Schedule {
        Schedule::every(self.every)
    }
    fn needs_contacts(&self) -> bool {
        true
    }
    fn observe(&mut self, at: &mut Sample<'_, D>) -> Result<(), SinkError> {
        let (t, step, cs) = (at.time(), at.steps(), at.contacts());
        at.sink()
            .ok_or("contact snapshots need the driver's sink")?
            .contacts(t, step, &cs)?;
        self.written += 1;
        Ok(())
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, SinkError> {
        Ok(self.written.to_le_bytes().to_vec())
    }
}

/// What to run and how often to write (`repro sim`).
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

/// Run `world` for `plan.duration` with frames and contact snapshots into
/// `sink`, calling `progress(fraction)` now and then.
pub fn run<D: Dim>(
    world: &mut World<D>,
    plan: &RunPlan,
    sink: &mut dyn Sink,
    progress: &mut dyn FnMut(f64),
) -> Result<RunStats, DemError> {
    run_with(world, plan, sink, progress, None, None)
}

/// [`run`] with checkpoints, or resumed from one. The states a checkpoint
/// of this run holds are, in order: the frames observer's (if frames are
/// written), the contacts observer's (if snapshots are taken), then the
/// sink's ([`Sink::checkpoint`]). To resume, restore the world and the sink
/// from the checkpoint and pass `(step, states)`.
pub fn run_with<D: Dim>(
    world: &mut World<D>,
    plan: &RunPlan,
    sink: &mut dyn Sink,
    progress: &mut dyn FnMut(f64),
    checkpoints: Option<&mut dyn Checkpointer<D>>,
    resume: Option<(u64, &[Vec<u8>])>,
) -> Result<RunStats, DemError> {
    world.check_time_step()?;
    let dt = world.dt();
    let steps = (plan.duration / dt).round() as u64;
    let mut frames = every(plan.frames_every, dt).map(Frames::every);
    let mut contacts = every(plan.contacts_every, dt).map(Contacts::every);
    if let Some((_, states)) = resume {
        let mut it = states.iter();
        let mut next = || {
            it.next().ok_or_else(|| {
                crate::checkpoint::CheckpointError::Mismatch(
                    "it holds fewer observer states than this run has observers".into(),
                )
            })
        };
        if let Some(f) = frames.as_mut() {
            f.restore(next()?)?;
        }
        if let Some(c) = contacts.as_mut() {
            c.restore(next()?)?;
        }
    }
    // pair forces are only stored for the evaluations a snapshot reads (with
    // no snapshots at all, for none)
    world.set_record_contacts(false);
    let out = {
        let mut d = Driver::new().sink(sink).progress(progress);
        if let Some(f) = frames.as_mut() {
            d = d.observe(f);
        }
        if let Some(c) = contacts.as_mut() {
            d = d.observe(c);
        }
        if let Some(c) = checkpoints {
            d = d.checkpoints(c);
        }
        if let Some((k, _)) = resume {
            d = d.resume_after(k);
        }
        d.run(world, Some(steps))
    };
    world.set_record_contacts(true);
    out?;
    Ok(RunStats {
        steps,
        frames: frames.map_or(0, |f| f.written),
        contact_snapshots: contacts.map_or(0, |c| c.written),
    })
}
