//! The `repro` command line. Thin: parsing arguments and wiring crates.

mod bench;
mod export_cmd;
mod pipe;
mod progress;
mod report_cmd;
mod sim;

use anyhow::Result;

/// mimalloc instead of glibc's malloc: a no-op `repro run` of 100,000 tasks
/// spent a fifth of its time in malloc/free (BENCHMARKS.md, "No-op run");
/// the engine's hot loops do not allocate, so results are unaffected.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;
use clap::{CommandFactory, Parser, Subcommand};
use std::path::PathBuf;

/// `0.1.0 (commit 1a2b3c4d5e6f, clean)`: the package version and the commit
/// the binary was built from, and whether tracked files differed from it.
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (",
    env!("REPRO_BUILD_COMMIT"),
    ")"
);

#[derive(Parser)]
#[command(
    name = "repro",
    version = VERSION,
    about = "Reproducible granular-flow research pipeline"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the pipeline (cached, incremental). Last line: ran=N cached=N failed=N.
    Run {
        #[arg(default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
        /// Thread budget shared by concurrent tasks and the threads inside them.
        #[arg(short = 'j', long)]
        jobs: Option<usize>,
        /// Only tasks whose id matches (substring, `*` wildcards) and what they need.
        #[arg(long)]
        only: Option<String>,
        /// Keep running everything that does not depend on a failed task.
        #[arg(long)]
        keep_going: bool,
        /// Re-run tasks even when cached (with --only: just the matching ones).
        #[arg(long)]
        force: bool,
        /// Print what would run and why, run nothing.
        #[arg(long)]
        dry_run: bool,
        /// Wall-time seconds between checkpoints of running simulations
        /// (default 600; 0: only when stopped by SIGTERM or Ctrl-C). A rerun
        /// resumes interrupted simulations from their checkpoints.
        #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
        checkpoint_every: Option<std::time::Duration>,
        /// Where tasks run: `local` (this machine) or `slurm` (one job per
        /// task through sbatch, job arrays per stage kind, against this
        /// store on a shared file system; configured by the `executor:`
        /// block of the pipeline file).
        #[arg(long, default_value = "local", value_parser = ["local", "slurm"])]
        executor: String,
    },
    /// Run one task of a batch the Slurm executor submitted (what its jobs
    /// run): the task's key is recomputed from the store and must be the one
    /// it was submitted with; outputs and record go into the store, the
    /// submitting `repro run` publishes them.
    RunTask {
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
        /// The batch's task list (one `id<TAB>key` per line).
        #[arg(long)]
        tasks: PathBuf,
        /// Which line of the list (Slurm's array index).
        #[arg(long)]
        index: usize,
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Run even when the store holds the task's record.
        #[arg(long)]
        force: bool,
        #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
        checkpoint_every: Option<std::time::Duration>,
    },
    /// State of every task: fresh, stale, missing or failed, with the reason.
    Status {
        #[arg(default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
        #[arg(long, default_value = "text", value_parser = ["text", "json"])]
        format: String,
    },
    /// The key inputs of a task and, when stale, what changed.
    Explain {
        task: String,
        #[arg(long, default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
    },
    /// Lineage of a published result file.
    Why { file: PathBuf },
    /// The task DAG as Graphviz dot or Mermaid.
    Dag {
        #[arg(default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
        #[arg(long, default_value = "dot", value_parser = ["dot", "mermaid"])]
        format: String,
    },
    /// JSON Schema of the experiment file format.
    Schema,
    /// Re-hash every stored object; --rerun N re-executes N cached tasks and flags nondeterminism.
    Verify {
        #[arg(default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
        #[arg(long, default_value_t = 0)]
        rerun: usize,
        /// Check a run archive (`repro archive`) instead: every file inside
        /// against its hash. Exit 0 intact, 1 naming what differs.
        #[arg(long, value_name = "FILE.zip")]
        archive: Option<PathBuf>,
    },
    /// Write the finished run of a profile as one zip file: a Workflow Run
    /// RO-Crate with the pipeline and experiment files, results and their
    /// provenance, the report, Cargo.lock, every task's key and content
    /// hashes, and machine metadata.
    Archive {
        #[arg(default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
        /// Default: repro-archive-<profile>.zip in the workspace.
        #[arg(long, value_name = "FILE.zip")]
        out: Option<PathBuf>,
    },
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions { shell: clap_complete::Shell },
    /// Print the man page (roff), generated from these definitions.
    Man,
    /// Delete stored objects and records no profile's current tasks use (or,
    /// with --profile, that profile's), and temporary task directories left
    /// by processes of this host that are no longer running.
    Gc {
        #[arg(default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
        /// List what would be removed; remove nothing.
        #[arg(long)]
        dry_run: bool,
    },
    /// Regenerate the report (report/index.html, figures/, README.md) from
    /// results/ — cached: nothing is redrawn when results/ did not change.
    Report {
        #[arg(default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        /// Print the path of the page to open (and nothing else on stdout).
        #[arg(long)]
        open: bool,
    },
    /// Run one simulation from a scenario file; writes DIR/frames.parquet,
    /// DIR/contacts.parquet (when contacts are requested) and DIR/run.json.
    Sim {
        scenario: std::path::PathBuf,
        #[arg(long)]
        out: std::path::PathBuf,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Wall-time seconds between checkpoints in DIR/.checkpoint (default
        /// 600; 0: only when stopped by SIGTERM or Ctrl-C). Run again with
        /// the same scenario and DIR to resume.
        #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
        checkpoint_every: Option<std::time::Duration>,
    },
    /// Write a run in another tool's format (`vtk`: ParaView).
    Export {
        #[command(subcommand)]
        what: ExportCmd,
    },
    /// Benchmarks of the engine.
    Bench {
        #[command(subcommand)]
        what: bench::BenchCmd,
    },
}

#[derive(Subcommand)]
enum ExportCmd {
    /// ParaView files: OUT/particles.pvd over one .vtu per frame (point
    /// arrays radius, velocity, omega, species, tag, id), OUT/contacts.pvd
    /// over .vtp branch lines with force magnitudes, OUT/walls.vtu.
    Vtk {
        /// A `repro sim` output directory, or a simulation task's id.
        source: String,
        #[arg(long)]
        out: PathBuf,
        /// The pipeline the task id belongs to.
        #[arg(long, default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
    },
}

/// A thread count a command may use: 1 to 8 × this machine's cores (more
/// only costs memory and scheduling; seen: `--threads 100000`).
pub fn check_threads(n: usize) -> std::result::Result<(), String> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    if n == 0 || n > 8 * cores {
        Err(format!(
            "{n} threads: give 1 to {} (8 × the {cores} cores of this machine)",
            8 * cores
        ))
    } else {
        Ok(())
    }
}

/// SIGTERM (Slurm's notice before a time-out or preemption, `kill`) and
/// SIGINT (Ctrl-C): running simulations write a checkpoint and stop, no new
/// task starts, and the next run resumes; a second signal ends the process
/// at once.
fn stop_on_signals() {
    #[cfg(unix)]
    {
        extern "C" fn on_signal(sig: libc::c_int) {
            pipeline::checkpoint::request_stop();
            let msg = b"\nstopping: simulations write a checkpoint and stop (the next run resumes them); signal again to quit at once\n";
            // only async-signal-safe calls here
            unsafe {
                libc::write(2, msg.as_ptr().cast(), msg.len());
                libc::signal(sig, libc::SIG_DFL);
            }
        }
        let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        unsafe {
            libc::signal(libc::SIGTERM, handler);
            libc::signal(libc::SIGINT, handler);
        }
    }
}

/// `--checkpoint-every`: seconds, finite and ≥ 0.
fn parse_seconds(s: &str) -> std::result::Result<std::time::Duration, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a number of seconds"))?;
    if !v.is_finite() || v < 0.0 || v > 1e9 {
        return Err(format!("{s} seconds: give 0 to 1e9"));
    }
    Ok(std::time::Duration::from_secs_f64(v))
}

fn main() {
    // `repro status | head` must end quietly, as any Unix filter does
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    // REPRO_BASELINE_ISA=1: the engine's hot loops run their baseline x86-64
    // build even on an AVX2 CPU (results are the same bits; for benchmarks)
    if std::env::var_os("REPRO_BASELINE_ISA").is_some_and(|v| v == "1") {
        dem::isa::force_baseline(true);
    }
    // REPRO_SCALAR_SHAPED=1: shaped 2D pairs one at a time instead of four
    // (the same bits; for benchmarks)
    if std::env::var_os("REPRO_SCALAR_SHAPED").is_some_and(|v| v == "1") {
        dem::world::force_scalar_shaped(true);
    }
    // REPRO_SCALAR_ROUND=1: the touching pairs of a round 3D world one at a
    // time instead of four (the same bits; for benchmarks)
    if std::env::var_os("REPRO_SCALAR_ROUND").is_some_and(|v| v == "1") {
        dem::world::force_scalar_round(true);
    }
    if matches!(
        cli.cmd,
        Cmd::Run { .. } | Cmd::Sim { .. } | Cmd::RunTask { .. }
    ) {
        stop_on_signals();
    }
    let r: Result<i32> = match cli.cmd {
        Cmd::Bench { what } => bench::run(what),
        Cmd::Export {
            what:
                ExportCmd::Vtk {
                    source,
                    out,
                    pipeline,
                    profile,
                },
        } => export_cmd::vtk(&source, &out, &pipeline, profile),
        Cmd::Run {
            pipeline,
            profile,
            jobs,
            only,
            keep_going,
            force,
            dry_run,
            checkpoint_every,
            executor,
        } => pipe::run(
            &pipeline,
            profile,
            jobs,
            only,
            keep_going,
            force,
            dry_run,
            checkpoint_every,
            &executor,
        ),
        Cmd::RunTask {
            pipeline,
            profile,
            tasks,
            index,
            threads,
            force,
            checkpoint_every,
        } => pipe::run_task(
            &pipeline,
            profile,
            &tasks,
            index,
            threads,
            force,
            checkpoint_every,
        ),
        Cmd::Status {
            pipeline,
            profile,
            format,
        } => pipe::status(&pipeline, profile, format == "json"),
        Cmd::Explain {
            task,
            pipeline,
            profile,
        } => pipe::explain(&pipeline, profile, &task),
        Cmd::Why { file } => pipe::why(&file),
        Cmd::Dag {
            pipeline,
            profile,
            format,
        } => pipe::dag(&pipeline, profile, &format),
        Cmd::Schema => pipe::schema(),
        Cmd::Verify {
            archive: Some(file),
            ..
        } => pipe::verify_archive(&file),
        Cmd::Verify {
            pipeline,
            profile,
            rerun,
            archive: None,
        } => pipe::verify(&pipeline, profile, rerun),
        Cmd::Archive {
            pipeline,
            profile,
            out,
        } => pipe::archive(&pipeline, profile, out),
        Cmd::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "repro", &mut std::io::stdout());
            Ok(0)
        }
        Cmd::Man => clap_mangen::Man::new(Cli::command())
            .render(&mut std::io::stdout())
            .map(|_| 0)
            .map_err(Into::into),
        Cmd::Gc {
            pipeline,
            profile,
            dry_run,
        } => pipe::gc(&pipeline, profile, dry_run),
        Cmd::Report { pipeline, open } => report_cmd::run(&pipeline, open),
        Cmd::Sim {
            scenario,
            out,
            threads,
            checkpoint_every,
        } => sim::run(&scenario, &out, threads, checkpoint_every),
    };
    match r {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(1);
        }
    }
}
