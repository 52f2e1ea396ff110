//! Checkpoints: the bytes of a run's complete state, and the hook through
//! which the driver writes them.
//!
//! [`World::save_state`](crate::World::save_state) writes every bit of state
//! the next step reads — particles in storage order with their forces and the
//! pending half kick, the Verlet list with the tangential histories in list
//! order, the reference positions of the rebuild test, wall slots, wall
//! candidates, the walls' geometry and motion, time, step and rebuild counters —
//! and [`World::restore_state`](crate::World::restore_state) puts them back into a
//! world built from the same setup (same walls, pair table and materials), so
//! that the run goes on bitwise as if it had never stopped. Construction-time
//! settings (pair table, materials, contact options) are not in the bytes: the
//! caller rebuilds them from its input and must refuse a checkpoint of another
//! input or code version (the pipeline keys checkpoints by the task's cache
//! key; `repro sim` records the scenario's hash and the code fingerprint).
//!
//! The encoding is little-endian and self-checking: a magic word, a format
//! version, and lengths before every array, so a truncated or foreign file is
//! an error ([`CheckpointError`]), never a misread state.

use crate::math::{Dim, Vector};
use crate::sink::SinkError;
use crate::world::World;
use thiserror::Error;

/// Version of the checkpoint encoding; bump it whenever the layout changes.
pub const FORMAT_VERSION: u32 = 5;

/// A checkpoint that cannot be used.
#[derive(Debug, Error)]
pub enum CheckpointError {
    #[error("the checkpoint is truncated (needed {needed} more bytes for {what})")]
    Truncated { what: &'static str, needed: usize },
    #[error("not a checkpoint of this kind (expected the magic word {expected:?})")]
    Magic { expected: &'static str },
    #[error("checkpoint format version {found}, this build reads version {expected}")]
    Version { found: u32, expected: u32 },
    #[error("the checkpoint does not fit this run: {0}")]
    Mismatch(String),
}

/// Appends little-endian values to a byte buffer.
#[derive(Default, Debug)]
pub struct Encoder {
    pub bytes: Vec<u8>,
}

impl Encoder {
    pub fn new() -> Self {
        Encoder::default()
    }
    pub fn magic(&mut self, m: &str) {
        self.bytes.extend_from_slice(m.as_bytes());
        self.u32(FORMAT_VERSION);
    }
    pub fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn bool(&mut self, v: bool) {
        self.u8(v as u8);
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.bytes.extend_from_slice(b);
    }
    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }
    pub fn u8s(&mut self, v: &[u8]) {
        self.bytes(v);
    }
    pub fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|&x| self.u32(x));
    }
    pub fn u64s(&mut self, v: &[u64]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|&x| self.u64(x));
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|&x| self.f64(x));
    }
    /// A vector type's stored components (exact bits).
    pub fn vector<V: Vector>(&mut self, v: V) {
        (0..V::N).for_each(|k| self.f64(v.get(k)));
    }
    pub fn vectors<V: Vector>(&mut self, v: &[V]) {
        self.u64(v.len() as u64);
        self.bytes.reserve(v.len() * V::N * 8);
        v.iter().for_each(|&x| self.vector(x));
    }
}

/// Reads what an [`Encoder`] wrote, checking every length.
pub struct Decoder<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Decoder<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Decoder { bytes, at: 0 }
    }
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CheckpointError> {
        let left = self.bytes.len() - self.at;
        if n > left {
            return Err(CheckpointError::Truncated {
                what,
                needed: n - left,
            });
        }
        let s = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    /// Check the magic word and the format version.
    pub fn magic(&mut self, m: &'static str) -> Result<(), CheckpointError> {
        let found = self
            .take(m.len(), "the magic word")
            .map_err(|_| CheckpointError::Magic { expected: m })?;
        if found != m.as_bytes() {
            return Err(CheckpointError::Magic { expected: m });
        }
        let v = self.u32("the format version")?;
        if v != FORMAT_VERSION {
            return Err(CheckpointError::Version {
                found: v,
                expected: FORMAT_VERSION,
            });
        }
        Ok(())
    }
    pub fn u8(&mut self, what: &'static str) -> Result<u8, CheckpointError> {
        Ok(self.take(1, what)?[0])
    }
    pub fn u32(&mut self, what: &'static str) -> Result<u32, CheckpointError> {
        Ok(u32::from_le_bytes(self.take(4, what)?.try_into().unwrap()))
    }
    pub fn u64(&mut self, what: &'static str) -> Result<u64, CheckpointError> {
        Ok(u64::from_le_bytes(self.take(8, what)?.try_into().unwrap()))
    }
    pub fn f64(&mut self, what: &'static str) -> Result<f64, CheckpointError> {
        Ok(f64::from_le_bytes(self.take(8, what)?.try_into().unwrap()))
    }
    pub fn bool(&mut self, what: &'static str) -> Result<bool, CheckpointError> {
        Ok(self.u8(what)? != 0)
    }
    /// A length that must fit in the bytes left at `size` bytes per item.
    fn len(&mut self, size: usize, what: &'static str) -> Result<usize, CheckpointError> {
        let n = self.u64(what)?;
        let left = (self.bytes.len() - self.at) as u64;
        match n.checked_mul(size as u64) {
            Some(b) if b <= left => Ok(n as usize),
            _ => Err(CheckpointError::Truncated {
                what,
                needed: n.saturating_mul(size as u64).saturating_sub(left) as usize,
            }),
        }
    }
    pub fn bytes(&mut self, what: &'static str) -> Result<&'a [u8], CheckpointError> {
        let n = self.len(1, what)?;
        self.take(n, what)
    }
    pub fn str(&mut self, what: &'static str) -> Result<String, CheckpointError> {
        let b = self.bytes(what)?;
        String::from_utf8(b.to_vec())
            .map_err(|_| CheckpointError::Mismatch(format!("{what} is not UTF-8")))
    }
    pub fn u8s(&mut self, what: &'static str) -> Result<Vec<u8>, CheckpointError> {
        Ok(self.bytes(what)?.to_vec())
    }
    pub fn u32s(&mut self, what: &'static str) -> Result<Vec<u32>, CheckpointError> {
        let n = self.len(4, what)?;
        (0..n).map(|_| self.u32(what)).collect()
    }
    pub fn u64s(&mut self, what: &'static str) -> Result<Vec<u64>, CheckpointError> {
        let n = self.len(8, what)?;
        (0..n).map(|_| self.u64(what)).collect()
    }
    pub fn f64s(&mut self, what: &'static str) -> Result<Vec<f64>, CheckpointError> {
        let n = self.len(8, what)?;
        (0..n).map(|_| self.f64(what)).collect()
    }
    pub fn vector<V: Vector>(&mut self, what: &'static str) -> Result<V, CheckpointError> {
        let mut c = [0.0; 3];
        for x in c.iter_mut().take(V::N) {
            *x = self.f64(what)?;
        }
        Ok(V::from_fn(|k| c[k]))
    }
    pub fn vectors<V: Vector>(&mut self, what: &'static str) -> Result<Vec<V>, CheckpointError> {
        let n = self.len(8 * V::N, what)?;
        (0..n).map(|_| self.vector(what)).collect()
    }
    /// Everything has been read.
    pub fn finish(&self, what: &'static str) -> Result<(), CheckpointError> {
        if self.at != self.bytes.len() {
            return Err(CheckpointError::Mismatch(format!(
                "{} bytes left over after {what}",
                self.bytes.len() - self.at
            )));
        }
        Ok(())
    }
}

/// Where the driver writes checkpoints of a run ([`crate::driver::Driver::checkpoints`]).
///
/// Checkpoints are taken between steps, after the observers of the step have
/// fired; taking one changes nothing in the world, so *when* they are taken
/// (the wall clock decides) never shows in the results.
pub trait Checkpointer<D: Dim> {
    /// Asked after the observers of every run step that is a multiple of
    /// [`crate::driver::CHECKPOINT_POLL`]: take a checkpoint now? (An
    /// implementation reads a clock or a stop request.)
    fn due(&mut self, run_step: u64) -> bool;
    /// Store one: the world, the step of the run it was taken after, and the
    /// state of each observer (in the driver's order, from
    /// [`crate::driver::Observer::checkpoint`]).
    fn save(
        &mut self,
        world: &World<D>,
        run_step: u64,
        observers: Vec<Vec<u8>>,
    ) -> Result<(), SinkError>;
    /// After a save: end the run here ([`crate::DemError::Interrupted`]),
    /// e.g. because the process was asked to stop.
    fn stop_now(&self) -> bool {
        false
    }
}
