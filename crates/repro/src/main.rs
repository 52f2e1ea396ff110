//! The `repro` command line. Thin: parsing arguments and wiring crates.

mod bench;
mod pipe;
mod progress;
mod report_cmd;
mod sim;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "repro",
    version,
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
    },
    /// State of every task: fresh, stale, missing or failed, with the reason.
    Status {
        #[arg(default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
        #[arg(long, default_value = "text")]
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
        #[arg(long, default_value = "dot")]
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
    },
    /// Delete stored objects and records no profile's current tasks use.
    Gc {
        #[arg(default_value = "pipeline.yaml")]
        pipeline: PathBuf,
        #[arg(long)]
        profile: Option<String>,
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
    },
    /// Benchmarks of the engine.
    Bench {
        #[command(subcommand)]
        what: bench::BenchCmd,
    },
}

fn main() {
    // `repro status | head` must end quietly, as any Unix filter does
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let r: Result<i32> = match cli.cmd {
        Cmd::Bench { what } => bench::run(what),
        Cmd::Run {
            pipeline,
            profile,
            jobs,
            only,
            keep_going,
            force,
            dry_run,
        } => pipe::run(&pipeline, profile, jobs, only, keep_going, force, dry_run),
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
            pipeline,
            profile,
            rerun,
        } => pipe::verify(&pipeline, profile, rerun),
        Cmd::Gc { pipeline, profile } => pipe::gc(&pipeline, profile),
        Cmd::Report { pipeline, open } => report_cmd::run(&pipeline, open),
        Cmd::Sim {
            scenario,
            out,
            threads,
        } => sim::run(&scenario, &out, threads),
    };
    match r {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(1);
        }
    }
}
