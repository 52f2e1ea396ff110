//! The checkpointed phases of a simulate stage (the kiln's and the
//! stirrer's): a settling phase, then a recorded run (the rotation), each
//! run by the engine's driver with a [`Checkpointer`] that stores where the
//! task stands through [`pipeline::checkpoint`]. A task restarted from a
//! checkpoint rebuilds its world from the parameters, restores the state
//! into it and goes on; a checkpoint that does not fit (another phase
//! layout, a damaged recorder) is discarded and the task starts over.

use dem::checkpoint::{CheckpointError, Checkpointer, Decoder, Encoder};
use dem::{Dim, World};
use pipeline::checkpoint::TaskCheckpoint;
use pipeline::{StageContext, StageError};

/// Where a checkpoint of a simulate stage was taken.
pub(crate) enum Resume {
    Fresh,
    /// While settling, after run step `step`; `times` are what the stage
    /// needs to go on (the settling start, …).
    Settle {
        times: Vec<f64>,
        step: u64,
        world: Vec<u8>,
    },
    /// During the recorded run, after run step `step`, with the recorder's
    /// state.
    Run {
        step: u64,
        world: Vec<u8>,
        recorder: Vec<u8>,
    },
}

impl Resume {
    pub fn encode(&self, magic: &'static str) -> Vec<u8> {
        let mut e = Encoder::new();
        e.magic(magic);
        match self {
            Resume::Fresh => e.u8(0),
            Resume::Settle { times, step, world } => {
                e.u8(1);
                e.f64s(times);
                e.u64(*step);
                e.bytes(world);
            }
            Resume::Run {
                step,
                world,
                recorder,
            } => {
                e.u8(2);
                e.u64(*step);
                e.bytes(world);
                e.bytes(recorder);
            }
        }
        e.bytes
    }

    pub fn decode(b: &[u8], magic: &'static str) -> Result<Self, CheckpointError> {
        let mut d = Decoder::new(b);
        d.magic(magic)?;
        let r = match d.u8("the phase")? {
            0 => Resume::Fresh,
            1 => Resume::Settle {
                times: d.f64s("the settling's times")?,
                step: d.u64("the step")?,
                world: d.bytes("the world")?.to_vec(),
            },
            2 => Resume::Run {
                step: d.u64("the step")?,
                world: d.bytes("the world")?.to_vec(),
                recorder: d.bytes("the recorder")?.to_vec(),
            },
            k => return Err(CheckpointError::Mismatch(format!("unknown phase {k}"))),
        };
        d.finish("the checkpoint")?;
        Ok(r)
    }
}

/// Writes the task's checkpoints for one phase: the settling (with its
/// `times`) or, with `settle: None`, the recorded run (the first
/// observer's state is the recorder's).
pub(crate) struct PhaseCheckpoints<'c, 'a> {
    pub ck: &'c TaskCheckpoint<'a>,
    pub magic: &'static str,
    pub settle: Option<Vec<f64>>,
}

impl<D: Dim> Checkpointer<D> for PhaseCheckpoints<'_, '_> {
    fn due(&mut self, _run_step: u64) -> bool {
        self.ck.due()
    }
    fn save(
        &mut self,
        world: &World<D>,
        step: u64,
        observers: Vec<Vec<u8>>,
    ) -> Result<(), dem::sink::SinkError> {
        let r = match &self.settle {
            Some(times) => Resume::Settle {
                times: times.clone(),
                step,
                world: world.save_state(),
            },
            None => Resume::Run {
                step,
                world: world.save_state(),
                recorder: observers.into_iter().next().unwrap_or_default(),
            },
        };
        self.ck
            .save(&r.encode(self.magic))
            .map_err(|e| e.to_string())?;
        Ok(())
    }
    fn stop_now(&self) -> bool {
        self.ck.stop_now()
    }
}

/// The recorded run: `steps` steps of `w` with its recorder, checkpointed
/// with the task's checkpoint (if any), or the rest of them after the
/// checkpoint taken at run step `resume_after`.
pub(crate) fn run_recorded<D: Dim>(
    ctx: &StageContext,
    magic: &'static str,
    w: &mut World<D>,
    recorder: &mut dyn dem::driver::Observer<D>,
    resume_after: Option<u64>,
    steps: u64,
) -> Result<dem::driver::Outcome, dem::DemError> {
    let mut cks = ctx.checkpoint.map(|ck| PhaseCheckpoints {
        ck,
        magic,
        settle: None,
    });
    let mut d = dem::driver::Driver::new().observe(recorder);
    if let Some(c) = cks.as_mut() {
        d = d.checkpoints(c);
    }
    if let Some(k) = resume_after {
        d = d.resume_after(k);
    }
    d.run(w, Some(steps))
}

/// The engine's error as the stage's: a requested stop stays an interruption.
pub(crate) fn dem_error(e: dem::DemError) -> StageError {
    match e {
        dem::DemError::Interrupted { step } => {
            StageError::Interrupted(format!("after step {step} of its phase"))
        }
        e => StageError::Failed(e.to_string()),
    }
}

/// Prefix of the error by which a stage says that its checkpoint is unusable.
const UNUSABLE: &str = "unusable checkpoint: ";

/// The error that makes [`run_resumable`] discard the checkpoint and start over.
pub(crate) fn unusable(e: &dyn std::fmt::Display) -> StageError {
    StageError::Failed(format!("{UNUSABLE}{e}"))
}

/// Run a stage from its checkpoint (decoded with `magic`) or from the
/// start; `run_from` reports a checkpoint that does not fit with
/// [`unusable`], and then the task starts over.
pub(crate) fn run_resumable(
    ctx: &StageContext,
    magic: &'static str,
    run_from: impl Fn(Resume) -> Result<(), StageError>,
) -> Result<(), StageError> {
    let resume = match ctx.checkpoint.and_then(|c| c.load()) {
        None => Resume::Fresh,
        Some(b) => Resume::decode(&b, magic).unwrap_or_else(|e| {
            ctx.checkpoint.unwrap().discard(&e.to_string());
            Resume::Fresh
        }),
    };
    if let Resume::Fresh = resume {
        return run_from(Resume::Fresh);
    }
    match run_from(resume) {
        Err(StageError::Failed(why)) if why.starts_with(UNUSABLE) => {
            ctx.checkpoint.unwrap().discard(&why[UNUSABLE.len()..]);
            run_from(Resume::Fresh)
        }
        r => r,
    }
}

/// Encode the marks of a recorder's tables at a checkpoint.
pub(crate) fn encode_marks(e: &mut Encoder, marks: &[store::TableMark]) {
    for m in marks {
        e.u32(m.parts);
        e.u64(m.rows);
    }
}

/// Decode `n` table marks written by [`encode_marks`].
pub(crate) fn decode_marks(
    d: &mut Decoder<'_>,
    n: usize,
) -> Result<Vec<store::TableMark>, CheckpointError> {
    (0..n)
        .map(|_| {
            Ok(store::TableMark {
                parts: d.u32("a table mark")?,
                rows: d.u64("a table mark")?,
            })
        })
        .collect()
}
