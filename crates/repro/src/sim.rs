//! `repro sim SCENARIO.yaml --out DIR`: one simulation from a scenario file.

use anyhow::{Context, Result};
use dem::sink::{Sink, SinkError};
use dem::{ContactState, ParticleState};
use scenario::ScenarioError;
use std::path::{Path, PathBuf};
use std::time::Instant;
use store::{ContactRow, ParticleRow, SimWriter};

/// Adapts the engine's sink to the Parquet writer.
struct ParquetSink(SimWriter);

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
            }),
        )?;
        Ok(())
    }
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
        .map(|w| match w.kind {
            scenario::WallKind::Plane { point, normal } => {
                export::WallGeometry::Plane { point, normal }
            }
            scenario::WallKind::Cylinder {
                point,
                axis,
                radius,
            } => export::WallGeometry::Cylinder {
                point,
                axis,
                radius,
            },
        })
        .collect()
}

/// Exit code 2 for bad input (every problem printed), 1 for a failed run.
pub fn run(file: &Path, out: &Path, threads: Option<usize>) -> Result<i32> {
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
        clear_previous_run(out)?;
        let meta = vec![
            ("repro.scenario".to_string(), file.display().to_string()),
            ("repro.version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ];
        let writer = SimWriter::create(out, sc.output.contacts_every.is_some(), &meta)?;
        let mut sink = ParquetSink(writer);
        let bar = crate::progress::bar(&format!("sim {}", file.display()));
        let t0 = Instant::now();
        let stats = built.world.run(&built.plan, &mut sink, &mut |f| bar.set_fraction(f));
        let wall = t0.elapsed().as_secs_f64();
        bar.finish();
        let stats = stats.with_context(|| format!("simulation of {} failed (outputs so far not published)", file.display()))?;
        let (frame_rows, contact_rows) = sink.0.finish()?;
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
            "particle_steps_per_second": if wall > 0.0 { n as f64 * stats.steps as f64 / wall } else { 0.0 },
            "threads": rayon::current_num_threads(),
            "state_hash": store::hash_bytes(&built.world.state_bytes()),
            // the geometry, so that `repro export vtk` can draw the walls
            "walls": export::vtk::walls_json(&walls_of(&sc)),
        });
        store::write_atomic(&out.join("run.json"), serde_json::to_string_pretty(&report)?.as_bytes())?;
        println!("wrote {} ({} frames, {} steps, {:.2} s)", PathBuf::from(out).display(), stats.frames, stats.steps, wall);
        if sc.output.vtk {
            let vtk = out.join("vtk");
            let s = export::export_run(&export::RunFiles::of_dir(out)?, &vtk, &walls_of(&sc))?;
            println!("wrote {} ({} frames for ParaView: open particles.pvd)", vtk.display(), s.frames);
        }
        Ok(0)
    })
}
