//! Progress of a render on stderr: a bar when stderr is a terminal, one line per completed
//! pass otherwise (logs, and the tests that wait for a pass before they interrupt a render),
//! nothing with --quiet.

use ibl_integrator::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU32, Ordering};

/// Turns the integrator's progress reports into a bar or lines.
pub struct Reporter {
    bar: Option<ProgressBar>,
    lines: bool,
    target_spp: u32,
    passes: AtomicU32,
}

impl Reporter {
    /// A reporter for a render from `start_spp` to `target_spp` of `pixels` pixels.
    pub fn new(quiet: bool, pixels: u64, start_spp: u32, target_spp: u32) -> Reporter {
        let terminal = std::io::stderr().is_terminal();
        let bar = (!quiet && terminal).then(|| {
            let total = pixels * u64::from(target_spp - start_spp);
            let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            b.set_style(
                ProgressStyle::with_template(
                    "{bar:40} {percent:>3}% {elapsed_precise} eta {eta} {msg}",
                )
                .expect("static template"),
            );
            b
        });
        Reporter {
            bar,
            lines: !quiet && !terminal,
            target_spp,
            passes: AtomicU32::new(0),
        }
    }

    /// Takes one report (called from the worker threads).
    pub fn report(&self, p: Progress) {
        match p {
            Progress::Samples(n) => {
                if let Some(b) = &self.bar {
                    b.inc(n);
                }
            }
            Progress::Pass { spp, seconds } => {
                let k = self.passes.fetch_add(1, Ordering::Relaxed) + 1;
                if let Some(b) = &self.bar {
                    b.set_message(format!("{spp}/{} spp", self.target_spp));
                }
                if self.lines {
                    eprintln!(
                        "render: pass {k} done: {spp}/{} spp ({seconds:.2} s)",
                        self.target_spp
                    );
                }
            }
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
