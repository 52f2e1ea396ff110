//! `repro export vtk SOURCE --out DIR`: a run as ParaView files.

use anyhow::{Context, Result, bail};
use export::RunFiles;
use std::path::Path;

/// SOURCE is a `repro sim` output directory, or the id of a pipeline task
/// whose stored outputs hold `frames.parquet` (a simulation task; it must be
/// fresh, so that the files are the current code's).
pub fn vtk(source: &str, out: &Path, pipeline: &Path, profile: Option<String>) -> Result<i32> {
    let dir = Path::new(source);
    if dir.is_dir() {
        let run = match RunFiles::of_dir(dir) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("error: {e}");
                return Ok(2);
            }
        };
        return write(&run, out, &export::vtk::recorded_walls(dir));
    }
    crate::pipe::with_task_outputs(pipeline, profile, source, |outputs| {
        let Some(frames) = outputs.get(store::frames::FRAMES_FILE) else {
            let names: Vec<&str> = outputs.keys().map(|k| k.as_str()).collect();
            bail!(
                "task {source} has no {} among its outputs ({}): it is not a simulation",
                store::frames::FRAMES_FILE,
                names.join(", ")
            );
        };
        let run = RunFiles {
            frames: frames.clone(),
            contacts: outputs.get(store::frames::CONTACTS_FILE).cloned(),
        };
        // a study's walls are not recorded with its frames: particles and
        // contacts only
        write(&run, out, &[])
    })
}

fn write(run: &RunFiles, out: &Path, walls: &[export::WallGeometry]) -> Result<i32> {
    let s = export::export_run(run, out, walls)
        .with_context(|| format!("exporting {}", run.frames.display()))?;
    println!(
        "wrote {}: {} frames (particles.pvd){}{}",
        out.display(),
        s.frames,
        if s.contact_snapshots > 0 {
            format!(", {} contact snapshots (contacts.pvd)", s.contact_snapshots)
        } else {
            String::new()
        },
        if s.walls > 0 {
            format!(", {} walls (walls.vtu)", s.walls)
        } else {
            String::new()
        }
    );
    Ok(0)
}
