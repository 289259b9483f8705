//! `cargo xtask`: benchmarks, asset generation, reports and fuzzing, in the manner of rust-analyzer's
//! xtask — plain Rust instead of shell scripts, so it runs wherever cargo does.

mod bench;
mod converge;
mod fuzz;
mod gen_scenes;
mod render_bin;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "cargo xtask", about = "ibl project automation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs the benchmarks and prints figures (medians over repeated runs) and ratios.
    Bench(bench::BenchArgs),
    /// Writes the generated assets under scenes/ (sky, knot models, measured pack).
    GenScenes,
    /// Convergence report: MSE against a reference, per strategy, over an spp ladder.
    Converge(converge::ConvergeArgs),
    /// Fuzzes a loader of untrusted files (or `all`): mutated inputs, crashes recorded.
    Fuzz(fuzz::FuzzArgs),
    /// Internal: one fuzz worker process under a memory cap (started by `fuzz`).
    #[command(hide = true)]
    FuzzWorker(fuzz::WorkerArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Bench(args) => bench::run(&args),
        Command::GenScenes => gen_scenes::run(),
        Command::Converge(args) => converge::run(&args),
        Command::Fuzz(args) => fuzz::run(&args),
        Command::FuzzWorker(args) => fuzz::worker(&args),
    }
}
