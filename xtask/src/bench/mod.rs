//! `cargo xtask bench`: one module per area; each prints its own table.

pub mod accel;
pub mod brdf;
pub mod capture;
pub mod capture_convert;
pub mod envmap;
pub mod farm;
pub mod render;

use clap::Args;

/// Options shared by every benchmark group.
#[derive(Args, Clone, Debug)]
pub struct BenchArgs {
    /// Only run the groups whose name contains one of these words (accel, envmap, brdf, render,
    /// capture); `farm` runs only when named (it needs Ray).
    pub filter: Vec<String>,
    /// Fewer repetitions and smaller inputs, for a quick look.
    #[arg(long)]
    pub quick: bool,
    /// Repetitions per measurement (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub reps: usize,
}

impl BenchArgs {
    /// Whether the group `name` was asked for.
    pub fn wants(&self, name: &str) -> bool {
        self.filter.is_empty() || self.filter.iter().any(|f| name.contains(f.as_str()))
    }
}

/// Median of a list of measurements (seconds, rates, ...).
pub fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// Runs `f` `reps` times and returns the median wall-clock seconds.
pub fn time_median(reps: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..reps.max(1))
            .map(|_| {
                let t = std::time::Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// Runs every benchmark group that was asked for.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    if args.wants("accel") {
        accel::run(args)?;
    }
    if args.wants("envmap") {
        envmap::run(args)?;
    }
    if args.wants("brdf") {
        brdf::run(args)?;
    }
    if args.wants("render") {
        render::run(args)?;
    }
    if args.wants("capture") {
        capture::run(args)?;
        capture_convert::run(args)?;
    }
    // Not in the default set: it needs Ray (target/farm-venv) and starts Ray instances.
    if args.filter.iter().any(|f| f == "farm") {
        farm::run(args)?;
    }
    Ok(())
}
