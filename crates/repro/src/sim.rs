//! `repro sim SCENARIO.yaml --out DIR`: one simulation from a scenario file.

use anyhow::{Context, Result};
use dem::checkpoint::{CheckpointError, Checkpointer, Decoder, Encoder};
use dem::sink::{Sink, SinkError};
use dem::{ContactState, ParticleState};
use scenario::ScenarioError;
use std::path::{Path, PathBuf};
use std::time::Instant;
use store::{ContactRow, ParticleRow, SimWriter};

/// Adapts the engine's sink to the Parquet writer; at a checkpoint the
/// writer closes its parts in `parts` (DIR/.checkpoint).
struct ParquetSink(SimWriter, PathBuf);

impl Sink for ParquetSink {
    fn frame(&mut self, time: f64, _step: u64, ps: &[ParticleState]) -> Result<(), SinkError> {
        self.0.frame(
            time,
            ps.iter().map(|p| ParticleRow {
                id: p.id,
                position: p.position,
                velocity: p.velocity,
                omega: p.omega,
                radius: p.radius,
                species: p.species,
                tag: p.tag,
                angle: p.angle,
                length: p.shape.length(),
            }),
        )?;
        Ok(())
    }
    fn contacts(&mut self, time: f64, _step: u64, cs: &[ContactState]) -> Result<(), SinkError> {
        self.0.contacts(
            time,
            cs.iter().map(|c| ContactRow {
                i: c.i,
                j: c.j.map_or(-1, |j| j as i64),
                wall: c.wall.map_or(-1, |w| w as i64),
                point: c.point,
                normal: c.normal,
                branch: c.branch,
                overlap: c.overlap,
                fn_mag: c.fn_mag,
                ft: c.ft,
                sliding: c.sliding,
                elongated: c.elongated as u32,
                second: c.second,
            }),
        )?;
        Ok(())
    }
    fn checkpoint(&mut self) -> Result<Vec<u8>, SinkError> {
        let (f, c) = self.0.checkpoint(&self.1)?;
        let mut e = Encoder::new();
        for m in std::iter::once(Some(f)).chain(std::iter::once(c)) {
            e.bool(m.is_some());
            let m = m.unwrap_or(store::TableMark { parts: 0, rows: 0 });
            e.u32(m.parts);
            e.u64(m.rows);
        }
        Ok(e.bytes)
    }
}

/// The table marks a [`ParquetSink`] checkpoint holds: (frames, contacts).
fn sink_marks(b: &[u8]) -> Result<(store::TableMark, Option<store::TableMark>), CheckpointError> {
    let mut d = Decoder::new(b);
    let mut mark = || -> Result<Option<store::TableMark>, CheckpointError> {
        let some = d.bool("a table mark")?;
        let m = store::TableMark {
            parts: d.u32("a table mark")?,
            rows: d.u64("a table mark")?,
        };
        Ok(some.then_some(m))
    };
    let f = mark()?.ok_or_else(|| CheckpointError::Mismatch("no frames table".into()))?;
    let c = mark()?;
    d.finish("the output's marks")?;
    Ok((f, c))
}

/// What a `repro sim` checkpoint holds: the run step it was taken after,
/// the world, and the observers' and the sink's states (see
/// [`dem::driver::run_with`]).
struct SimState {
    step: u64,
    world: Vec<u8>,
    states: Vec<Vec<u8>>,
}

const SIM_MAGIC: &str = "repro-sim";

impl SimState {
    fn encode(&self) -> Vec<u8> {
        let mut e = Encoder::new();
        e.magic(SIM_MAGIC);
        e.u64(self.step);
        e.bytes(&self.world);
        e.u64(self.states.len() as u64);
        for s in &self.states {
            e.bytes(s);
        }
        e.bytes
    }
    fn decode(b: &[u8]) -> Result<Self, CheckpointError> {
        let mut d = Decoder::new(b);
        d.magic(SIM_MAGIC)?;
        let step = d.u64("the step")?;
        let world = d.bytes("the world")?.to_vec();
        let n = d.u64("the states")?;
        let mut states = vec![];
        for _ in 0..n.min(16) {
            states.push(d.bytes("a state")?.to_vec());
        }
        d.finish("the simulation checkpoint")?;
        Ok(SimState {
            step,
            world,
            states,
        })
    }
}

/// Writes `repro sim` checkpoints through the pipeline's checkpoint file.
struct SimCheckpoints<'c, 'a>(&'c pipeline::checkpoint::TaskCheckpoint<'a>);

impl<D: dem::Dim> Checkpointer<D> for SimCheckpoints<'_, '_> {
    fn due(&mut self, _run_step: u64) -> bool {
        self.0.due()
    }
    fn save(
        &mut self,
        w: &dem::World<D>,
        step: u64,
        states: Vec<Vec<u8>>,
    ) -> Result<(), SinkError> {
        let st = SimState {
            step,
            world: w.save_state(),
            states,
        };
        self.0.save(&st.encode()).map_err(|e| e.to_string())?;
        Ok(())
    }
    fn stop_now(&self) -> bool {
        self.0.stop_now()
    }
}

/// The identity of a run's checkpoints: the scenario's bytes and the code
/// that builds and steps its world and writes its tables.
fn identity(scenario_bytes: &[u8]) -> String {
    store::hash_bytes(
        format!(
            "scenario={}\ndem={}\nscenario-code={}\nstore={}\nlinked={}",
            store::hash_bytes(scenario_bytes),
            dem::CODE_FINGERPRINT,
            scenario::CODE_FINGERPRINT,
            store::CODE_FINGERPRINT,
            dem::CODE_LINKED,
        )
        .as_bytes(),
    )
}

/// The files a run writes into its directory (and `vtk/`).
const RUN_FILES: [&str; 3] = [
    store::frames::FRAMES_FILE,
    store::frames::CONTACTS_FILE,
    "run.json",
];

/// Remove an earlier run's files from `out`, saying so, so that a new run's
/// directory never holds another run's contacts or ParaView frames (a run
/// without contacts would otherwise leave the old `contacts.parquet`).
fn clear_previous_run(out: &Path) -> Result<()> {
    let mut cleared = vec![];
    for f in RUN_FILES {
        let p = out.join(f);
        if p.is_file() {
            std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
            cleared.push(f.to_string());
        }
    }
    let vtk = out.join("vtk");
    if vtk.is_dir() {
        std::fs::remove_dir_all(&vtk).with_context(|| format!("removing {}", vtk.display()))?;
        cleared.push("vtk/".into());
    }
    if !cleared.is_empty() {
        eprintln!(
            "note: {} held an earlier run: removed its {}",
            out.display(),
            cleared.join(", ")
        );
    }
    Ok(())
}

/// The scenario's walls as geometry (what the VTK export draws).
pub fn walls_of(sc: &scenario::Scenario) -> Vec<export::WallGeometry> {
    sc.walls
        .iter()
        .map(|w| match &w.kind {
            // (a line is drawn where it starts)
            &scenario::WallKind::Plane { point, normal }
            | &scenario::WallKind::Line { point, normal, .. } => {
                export::WallGeometry::Plane { point, normal }
            }
            &scenario::WallKind::Cylinder {
                point,
                axis,
                radius,
            } => export::WallGeometry::Cylinder {
                point,
                axis,
                radius,
            },
            scenario::WallKind::Mesh { mesh, .. } => {
                let v: Vec<[f64; 3]> = mesh.0.vertices().collect();
                export::WallGeometry::Mesh {
                    triangles: mesh
                        .0
                        .triangles()
                        .iter()
                        .map(|t| t.map(|i| v[i as usize]))
                        .collect(),
                }
            }
        })
        .collect()
}

/// Exit code 2 for bad input (every problem printed), 1 for a failed run.
pub fn run(
    file: &Path,
    out: &Path,
    threads: Option<usize>,
    checkpoint_every: Option<std::time::Duration>,
) -> Result<i32> {
    let sc = match scenario::load(file) {
        Ok(s) => s,
        Err(ScenarioError::Invalid(p)) => {
            eprintln!("{p}");
            eprintln!("error: {} problem(s) in {}", p.len(), file.display());
            return Ok(2);
        }
        // missing, a directory, not UTF-8: an input error like the others
        Err(e @ ScenarioError::Io { .. }) => {
            eprintln!("error: {e}");
            return Ok(2);
        }
        Err(e) => return Err(e.into()),
    };
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        if let Err(e) = crate::check_threads(t) {
            eprintln!("error: {e}");
            return Ok(2);
        }
        b = b.num_threads(t);
    }
    let pool = b.build().context("thread pool")?;
    pool.install(|| -> Result<i32> {
        let mut built = match sc.build() {
            Ok(b) => b,
            Err(ScenarioError::Invalid(p)) => {
                eprintln!("{p}");
                eprintln!("error: {} problem(s) in {}", p.len(), file.display());
                return Ok(2);
            }
            Err(e) => return Err(e.into()),
        };
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        // one run at a time per directory, and never a mix of two runs' files
        let _lock = match pipeline::Lock::at(out.join(".sim.lock")) {
            Ok(l) => {
                if let Some(n) = &l.notice {
                    eprintln!("note: {n}");
                }
                l
            }
            Err(e) => {
                eprintln!("error: {} is being written by another run: {e}", out.display());
                return Ok(3);
            }
        };
        let scenario_bytes = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
        let every = pipeline::checkpoint::interval(checkpoint_every);
        let note = |m: &str| eprintln!("note: {m}");
        let ck = pipeline::checkpoint::TaskCheckpoint::new(out, "sim", &identity(&scenario_bytes), every, Some(&note));
        let parts = ck.dir().to_path_buf();
        // a checkpoint in DIR: resume it if it is this scenario's and this code's
        let resume = match ck.load_strict() {
            Ok(None) => None,
            Ok(Some(b)) => match SimState::decode(&b) {
                Ok(st) => Some(st),
                Err(e) => {
                    eprintln!("error: {}: the checkpoint cannot be read ({e}); remove {} to start again", out.display(), parts.display());
                    return Ok(2);
                }
            },
            Err(why) => {
                eprintln!(
                    "error: {} holds a checkpoint of another run ({why}): it is not resumed; remove {} to start this scenario from the beginning, or choose another --out",
                    out.display(),
                    parts.display()
                );
                return Ok(2);
            }
        };
        let meta = vec![
            ("repro.scenario".to_string(), file.display().to_string()),
            ("repro.version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ];
        let with_contacts = sc.output.contacts_every.is_some();
        let writer = match &resume {
            None => {
                clear_previous_run(out)?;
                SimWriter::create(out, with_contacts, &meta)?
            }
            Some(st) => {
                let restored = built
                    .world
                    .restore_state(&st.world)
                    .map_err(|e| e.to_string())
                    .and_then(|()| st.states.last().ok_or_else(|| "no output state".to_string()))
                    .and_then(|b| sink_marks(b).map_err(|e| e.to_string()))
                    .and_then(|m| {
                        if m.1.is_some() != with_contacts {
                            return Err("its contact output differs".to_string());
                        }
                        SimWriter::resume(out, &meta, &parts, m).map_err(|e| e.to_string())
                    });
                match restored {
                    Ok(w) => {
                        eprintln!(
                            "resuming {} from its checkpoint in {} after step {}",
                            file.display(),
                            parts.display(),
                            st.step
                        );
                        w
                    }
                    Err(e) => {
                        eprintln!("error: {}: the checkpoint does not fit this scenario ({e}); remove {} to start again", out.display(), parts.display());
                        return Ok(2);
                    }
                }
            }
        };
        let mut sink = ParquetSink(writer, parts.clone());
        let bar = crate::progress::bar(&format!("sim {}", file.display()));
        let t0 = Instant::now();
        let mut cks = SimCheckpoints(&ck);
        let stats = built.world.run_with(
            &built.plan,
            &mut sink,
            &mut |f| bar.set_fraction(f),
            Some(&mut cks),
            resume.as_ref().map(|st| (st.step, &st.states[..st.states.len() - 1])),
        );
        let wall = t0.elapsed().as_secs_f64();
        bar.finish();
        if let Err(dem::DemError::Interrupted { step }) = &stats {
            eprintln!(
                "stopped after step {step}: checkpoint in {}; run the same command again to resume",
                parts.display()
            );
            return Ok(1);
        }
        let stats = stats.with_context(|| format!("simulation of {} failed (outputs so far not published)", file.display()))?;
        let (frame_rows, contact_rows) = sink.0.finish()?;
        let resumed_after = resume.as_ref().map(|st| st.step);
        let n = built.world.len();
        let report = serde_json::json!({
            "scenario": file.display().to_string(),
            "dimension": built.world.dimension(),
            "particles": n,
            "steps": stats.steps,
            "dt": built.world.dt(),
            "critical_dt": built.world.critical_dt(),
            "duration": sc.duration,
            "frames": stats.frames,
            "frame_rows": frame_rows,
            "contact_snapshots": stats.contact_snapshots,
            "contact_rows": contact_rows,
            "wall_seconds": wall,
            "particle_steps_per_second": if wall > 0.0 { n as f64 * (stats.steps - resumed_after.unwrap_or(0)) as f64 / wall } else { 0.0 },
            "resumed_after_step": resumed_after,
            "threads": rayon::current_num_threads(),
            "state_hash": store::hash_bytes(&built.world.state_bytes()),
            // the geometry, so that `repro export vtk` can draw the walls
            "walls": export::vtk::walls_json(&walls_of(&sc)),
        });
        store::write_atomic(&out.join("run.json"), serde_json::to_string_pretty(&report)?.as_bytes())?;
        // the run is complete: its checkpoint (and the parts it names) goes
        ck.remove();
        println!("wrote {} ({} frames, {} steps, {:.2} s)", PathBuf::from(out).display(), stats.frames, stats.steps, wall);
        if sc.output.vtk {
            let vtk = out.join("vtk");
            let s = export::export_run(&export::RunFiles::of_dir(out)?, &vtk, &walls_of(&sc))?;
            println!("wrote {} ({} frames for ParaView: open particles.pvd)", vtk.display(), s.frames);
        }
        Ok(0)
    })
}
