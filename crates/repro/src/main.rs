//! The `repro` command line. Thin: parsing arguments and wiring crates.

mod bench;
mod progress;
mod sim;

use anyhow::Result;
use clap::{Parser, Subcommand};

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
    let cli = Cli::parse();
    let r: Result<i32> = match cli.cmd {
        Cmd::Bench { what } => bench::run(what),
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
