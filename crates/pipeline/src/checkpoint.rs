//! Checkpoints of long tasks: where they live, when they are due, and the
//! file that holds one.
//!
//! A task runs in `tmp/<key>.<host>.<pid>/`; a stage that can checkpoint
//! (a simulation) keeps its checkpoint in that directory's `.checkpoint/`
//! (the state file plus the parts of the tables written so far, see
//! `store::TableWriter::checkpoint`). When a process dies (kill -9, a
//! Slurm time-out or preemption), its directory stays; the next run of the
//! same key adopts it ([`crate::runner::run_task`]) and the stage resumes
//! from the checkpoint, bitwise as if it had never stopped. `.checkpoint/`
//! is removed before the outputs are ingested, so it never becomes an
//! output.
//!
//! The state file names the task's cache key: a checkpoint of another key —
//! other code, parameters, seed or inputs — is refused with a notice and the
//! task starts from zero, never misread. Its payload's BLAKE3 hash is
//! checked too (a damaged file is refused the same way).
//!
//! When: every [`DEFAULT_EVERY`] of wall time (CHOICE; `repro run
//! --checkpoint-every SECONDS`, 0 = never on the clock) and when the process
//! has been asked to stop ([`request_stop`], SIGTERM/SIGINT in the CLI).

use crate::stage::StageError;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Default interval between checkpoints of a running task (CHOICE: at most
/// ten minutes of work is lost to a kill; a checkpoint of the 16,000-sphere
/// drum costs well under a second, see BENCHMARKS.md).
pub const DEFAULT_EVERY: Duration = Duration::from_secs(600);

/// The interval a command line asks for: none given → [`DEFAULT_EVERY`];
/// zero → `None` (checkpoints only on a stop request).
pub fn interval(asked: Option<Duration>) -> Option<Duration> {
    match asked {
        None => Some(DEFAULT_EVERY),
        Some(d) if d.is_zero() => None,
        d => d,
    }
}

/// Name of the checkpoint directory inside a task's temporary directory.
pub const DIR_NAME: &str = ".checkpoint";
const STATE_FILE: &str = "state";
const MAGIC: &[u8] = b"repro-task-checkpoint\n";
const VERSION: u32 = 1;

static STOP: AtomicBool = AtomicBool::new(false);

/// Ask every running task to checkpoint and stop (the CLI's SIGTERM and
/// SIGINT handler calls this; it is safe in a signal handler).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Whether [`request_stop`] has been called.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// The checkpoint of one task run, handed to its stage through
/// [`crate::StageContext::checkpoint`].
pub struct TaskCheckpoint<'a> {
    dir: PathBuf,
    identity: String,
    every: Option<Duration>,
    last: Mutex<Instant>,
    notice: Option<&'a (dyn Fn(&str) + Sync)>,
    task: String,
}

impl<'a> TaskCheckpoint<'a> {
    /// The checkpoint of task `task` (key `identity`) running in `tmp`;
    /// `every`: the wall-time interval (`None`: only on a stop request).
    pub fn new(
        tmp: &Path,
        task: &str,
        identity: &str,
        every: Option<Duration>,
        notice: Option<&'a (dyn Fn(&str) + Sync)>,
    ) -> Self {
        TaskCheckpoint {
            dir: tmp.join(DIR_NAME),
            identity: identity.to_string(),
            every,
            last: Mutex::new(Instant::now()),
            notice,
            task: task.to_string(),
        }
    }

    /// Where parts of tables written so far go.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Is a checkpoint due (the interval has passed, or a stop was requested)?
    pub fn due(&self) -> bool {
        stop_requested()
            || self
                .every
                .is_some_and(|e| self.last.lock().unwrap().elapsed() >= e)
    }

    /// Should the stage stop after the checkpoint it just wrote?
    pub fn stop_now(&self) -> bool {
        stop_requested()
    }

    /// Say something about this task's checkpoint (resumed, refused).
    pub fn notice(&self, message: &str) {
        if let Some(n) = self.notice {
            n(&format!("{}: {message}", self.task));
        }
    }

    /// Write `payload` as the task's checkpoint (temp file, fsync, rename),
    /// after the stage has closed the parts it refers to.
    pub fn save(&self, payload: &[u8]) -> Result<(), StageError> {
        let mut b = Vec::with_capacity(payload.len() + 128);
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&(self.identity.len() as u64).to_le_bytes());
        b.extend_from_slice(self.identity.as_bytes());
        b.extend_from_slice(store::hash_bytes(payload).as_bytes());
        b.extend_from_slice(payload);
        store::write_atomic(&self.dir.join(STATE_FILE), &b)?;
        *self.last.lock().unwrap() = Instant::now();
        Ok(())
    }

    /// The payload of this task's checkpoint, if there is one that belongs
    /// to it. A checkpoint of another key or a damaged one is refused with
    /// a notice and removed (with its parts): the task starts from zero.
    pub fn load(&self) -> Option<Vec<u8>> {
        let path = self.dir.join(STATE_FILE);
        match self.load_strict() {
            Ok(p) => p,
            Err(why) => {
                self.notice(&format!(
                    "checkpoint {} refused ({why}); starting from the beginning",
                    path.display()
                ));
                self.clear();
                None
            }
        }
    }

    /// The payload of the checkpoint, `Ok(None)` without one, and why it is
    /// refused (another identity, damaged) as an error; nothing is removed.
    pub fn load_strict(&self) -> Result<Option<Vec<u8>>, String> {
        let Ok(bytes) = std::fs::read(self.dir.join(STATE_FILE)) else {
            return Ok(None);
        };
        parse(&bytes, &self.identity).map(|p| Some(p.to_vec()))
    }

    /// Remove the checkpoint (after the run it belongs to has finished).
    pub fn remove(&self) {
        remove_dir(&self.dir);
    }

    /// The stage could not use a checkpoint that belongs to it (it does not
    /// fit what the stage built): drop it, with everything the interrupted
    /// run wrote, and start from zero, saying why.
    pub fn discard(&self, why: &str) {
        self.notice(&format!(
            "checkpoint refused ({why}); starting from the beginning"
        ));
        self.clear();
    }

    /// Empty the task's directory (the checkpoint and the interrupted run's files).
    fn clear(&self) {
        remove_dir(&self.dir);
        if let Some(task_dir) = self.dir.parent()
            && let Ok(rd) = std::fs::read_dir(task_dir)
        {
            for e in rd.flatten() {
                let p = e.path();
                let _ = if p.is_dir() {
                    std::fs::remove_dir_all(&p)
                } else {
                    std::fs::remove_file(&p)
                };
            }
        }
    }
}

/// Remove the checkpoint in task directory `tmp` (its outputs are complete).
pub fn remove_in(tmp: &Path) {
    remove_dir(&tmp.join(DIR_NAME));
}

/// The state file goes first, so that a kill part-way never leaves a
/// checkpoint whose parts are gone.
fn remove_dir(dir: &Path) {
    let _ = std::fs::remove_file(dir.join(STATE_FILE));
    let _ = std::fs::remove_dir_all(dir);
}

/// Whether `tmp` holds a checkpoint state file (of any task).
pub fn has_checkpoint(tmp: &Path) -> bool {
    tmp.join(DIR_NAME).join(STATE_FILE).is_file()
}

fn parse<'b>(b: &'b [u8], identity: &str) -> Result<&'b [u8], String> {
    let rest = b.strip_prefix(MAGIC).ok_or("not a repro task checkpoint")?;
    let take = |r: &'b [u8], n: usize| -> Result<(&'b [u8], &'b [u8]), String> {
        (r.len() >= n)
            .then(|| r.split_at(n))
            .ok_or_else(|| "truncated".to_string())
    };
    let (v, rest) = take(rest, 4)?;
    let v = u32::from_le_bytes(v.try_into().unwrap());
    if v != VERSION {
        return Err(format!("format version {v}, this build reads {VERSION}"));
    }
    let (n, rest) = take(rest, 8)?;
    let n = u64::from_le_bytes(n.try_into().unwrap());
    let (id, rest) = take(rest, usize::try_from(n).map_err(|_| "truncated")?)?;
    if id != identity.as_bytes() {
        return Err(format!(
            "it belongs to task key {}, this task's key is {identity}: other code, parameters or inputs",
            String::from_utf8_lossy(id)
        ));
    }
    let (h, payload) = take(rest, 64)?;
    if h != store::hash_bytes(payload).as_bytes() {
        return Err("its content hash does not match: the file is damaged".into());
    }
    Ok(payload)
}
