//! Where output goes. The engine pushes frames and contact snapshots into a
//! [`Sink`]; the store crate implements one that writes Parquet.

use crate::world::{ContactState, ParticleState};

pub type SinkError = Box<dyn std::error::Error + Send + Sync>;

pub trait Sink {
    /// One frame: every particle, ordered by id.
    fn frame(&mut self, time: f64, step: u64, particles: &[ParticleState])
    -> Result<(), SinkError>;
    /// One contact snapshot.
    fn contacts(
        &mut self,
        _time: f64,
        _step: u64,
        _contacts: &[ContactState],
    ) -> Result<(), SinkError> {
        Ok(())
    }
    /// Make what has been written so far survive a kill and return what is
    /// needed to go on writing after a restart (driver checkpoints). Default:
    /// this sink cannot be checkpointed.
    fn checkpoint(&mut self) -> Result<Vec<u8>, SinkError> {
        Err("this output sink cannot be checkpointed".into())
    }
}

/// Keeps everything in memory (tests, analysis on the fly).
#[derive(Default, Debug)]
pub struct MemorySink {
    pub frames: Vec<(f64, Vec<ParticleState>)>,
    pub contacts: Vec<(f64, Vec<ContactState>)>,
}

impl Sink for MemorySink {
    fn frame(
        &mut self,
        time: f64,
        _step: u64,
        particles: &[ParticleState],
    ) -> Result<(), SinkError> {
        self.frames.push((time, particles.to_vec()));
        Ok(())
    }
    fn contacts(
        &mut self,
        time: f64,
        _step: u64,
        contacts: &[ContactState],
    ) -> Result<(), SinkError> {
        self.contacts.push((time, contacts.to_vec()));
        Ok(())
    }
}

/// Discards everything.
pub struct NullSink;

impl Sink for NullSink {
    fn frame(&mut self, _: f64, _: u64, _: &[ParticleState]) -> Result<(), SinkError> {
        Ok(())
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, SinkError> {
        Ok(vec![])
    }
}
