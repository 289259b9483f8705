//! Shards, crops and frames on the command line: `--samples A..B` (a partial of samples A..B
//! of every pixel, written as a checkpoint for `render merge`), `--crop` (a window of the
//! frame), `--frame K` and `--frames A..B` (an animated scene's frames, `OUT_####.EXT`).

use crate::checkpoint::{self, Identity};
use anyhow::{Context, Result, bail};
use ibl_integrator::{Accumulators, Crop};
use ibl_scene::{Animation, Scene};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The flags of this module (flattened into `render`'s own).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ShardArgs {
    /// Render only this window of the frame: columns X0..X1, rows Y0..Y1 (x from the left, y
    /// from the top, ends exclusive), pixels identical to the full render's.
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = crate::crop::parse)]
    pub crop: Option<Crop>,
    /// Render camera samples A (inclusive) to B (exclusive) of every pixel into a partial
    /// (`-o PART.ckpt`) for `render merge`.
    #[arg(long, value_name = "A..B", value_parser = parse_range, conflicts_with = "spp")]
    pub samples: Option<Range<u32>>,
    /// Render frame K of an animated scene (its `[animation]`).
    #[arg(long, value_name = "K", conflicts_with = "frames")]
    pub frame: Option<u32>,
    /// Render frames A (inclusive) to B (exclusive) of an animated scene, each to OUT with
    /// `_####` (the frame number) before its extension, or in place of a run of `#` in it.
    #[arg(long, value_name = "A..B", value_parser = parse_range, conflicts_with = "resume")]
    pub frames: Option<Range<u32>>,
}

/// Parses `A..B` with A < B.
pub fn parse_range(s: &str) -> Result<Range<u32>> {
    let parsed = s
        .split_once("..")
        .and_then(|(a, b)| Some(a.trim().parse::<u32>().ok()?..b.trim().parse::<u32>().ok()?));
    match parsed {
        Some(r) if r.start < r.end => Ok(r),
        Some(r) => bail!("`{s}` is empty: A..B needs A < B (B is exclusive), not {r:?}"),
        None => bail!("`{s}` is not a range A..B of whole numbers (B exclusive)"),
    }
}

/// Frame `k`'s file for the output pattern `output`: its first run of `#` replaced by `k`
/// padded to the run's length, else `_####` inserted before the extension.
pub fn frame_output(output: &Path, k: u32) -> PathBuf {
    let name = output
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let name = match name.find('#') {
        Some(i) => {
            let run = name[i..].chars().take_while(|&c| c == '#').count();
            format!("{}{k:0run$}{}", &name[..i], &name[i + run..])
        }
        None => match name.rsplit_once('.') {
            Some((stem, ext)) => format!("{stem}_{k:04}.{ext}"),
            None => format!("{name}_{k:04}"),
        },
    };
    output.with_file_name(name)
}

/// `--frame K`'s output: numbered only when it holds a run of `#`.
pub fn frame_output_if_pattern(output: &Path, k: u32) -> PathBuf {
    let has_run = output
        .file_name()
        .is_some_and(|n| n.to_string_lossy().contains('#'));
    if has_run {
        frame_output(output, k)
    } else {
        output.to_path_buf()
    }
}

impl ShardArgs {
    /// The flags that continue this render to its end: `--spp N`, or `--samples A..B`.
    pub fn continue_flags(&self, spp: u32) -> String {
        match &self.samples {
            Some(r) => format!("--samples {}..{}", r.start, r.end),
            None => format!("--spp {spp}"),
        }
    }

    /// What can be refused before loading: a shard must go to a partial (`.ckpt`).
    pub fn check(&self, output: &Path) -> Result<()> {
        let is_ckpt = output.extension().is_some_and(|e| e == "ckpt");
        if let Some(r) = &self.samples
            && !is_ckpt
        {
            bail!(
                "--samples {}..{}: a shard is a partial for `render merge`; write it to a .ckpt (-o PART.ckpt), not {}",
                r.start,
                r.end,
                output.display()
            );
        }
        Ok(())
    }

    /// Checks `--frames` against the scene's animation before the first frame is rendered.
    pub fn check_frames(&self, scene: &Path) -> Result<()> {
        let Some(r) = &self.frames else {
            return Ok(());
        };
        match Animation::of_file(scene)? {
            None => bail!(
                "--frames {}..{}: {} has no [animation]",
                r.start,
                r.end,
                scene.display()
            ),
            Some(a) if r.end > a.frames => bail!(
                "--frames {}..{}: {} has frames 0..{}",
                r.start,
                r.end,
                scene.display(),
                a.frames
            ),
            Some(_) => Ok(()),
        }
    }

    /// Loads the scene at the frame asked (frame 0 of an animated scene without `--frame`);
    /// returns it with the frame rendered (`None` for a still scene), as checkpoints record it.
    pub fn load(&self, path: &Path) -> Result<(Scene, Option<u32>)> {
        let animated = Animation::of_file(path)?.is_some();
        let scene = Scene::load_frame(path, self.frame)?;
        let frame = self.frame.or(animated.then_some(0));
        Ok((scene, frame))
    }

    /// The sample index the render ends at: B of `--samples A..B`, else the spp.
    pub fn end_sample(&self, spp: u32) -> u32 {
        self.samples.as_ref().map_or(spp, |r| r.end)
    }

    /// Fresh sums for the window and first sample asked, of the scene's frame.
    pub fn accumulators(&self, scene: &Scene) -> Result<Accumulators> {
        let (w, h) = (scene.camera.width, scene.camera.height);
        let first = self.samples.as_ref().map_or(0, |r| r.start);
        match self.crop {
            None => Accumulators::window(w, h, Crop::full(w, h), first),
            Some(c) => Accumulators::window(w, h, c, first).context("--crop"),
        }
    }

    /// The sums of the checkpoint at `path`, which must belong to this render and to the
    /// window and sample range asked, and end at most at `end`.
    pub fn resumed(&self, path: &Path, id: &Identity, end: u32) -> Result<Accumulators> {
        let what = || format!("--resume {}", path.display());
        let acc = checkpoint::read(path, id).with_context(what)?;
        let (w, h) = (id.width, id.height);
        let crop = self.crop.unwrap_or(Crop::full(w, h));
        let first = self.samples.as_ref().map_or(0, |r| r.start);
        if acc.crop() != crop {
            bail!(
                "{}: the checkpoint is of crop {}, this render is of crop {crop}",
                what(),
                acc.crop()
            );
        }
        if acc.first_sample() != first {
            bail!(
                "{}: the checkpoint holds samples {:?}, this render starts at sample {first}",
                what(),
                acc.samples()
            );
        }
        if acc.samples().end > end {
            bail!(
                "{}: the checkpoint already holds {} spp, more than {}",
                what(),
                acc.samples().end,
                self.continue_flags(end)
            );
        }
        Ok(acc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_and_empty_or_malformed_ones_are_refused() {
        assert_eq!(parse_range("3..17").unwrap(), 3..17);
        assert!(
            parse_range("5..5")
                .unwrap_err()
                .to_string()
                .contains("empty")
        );
        assert!(
            parse_range("6..5")
                .unwrap_err()
                .to_string()
                .contains("empty")
        );
        for bad in ["5", "a..b", "1..", "..4", "-1..3", "1...3"] {
            assert!(parse_range(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn frame_outputs_number_the_frames() {
        let f = |o: &str, k| frame_output(Path::new(o), k).display().to_string();
        assert_eq!(f("out/t.exr", 7), "out/t_0007.exr");
        assert_eq!(f("t.png", 12345), "t_12345.png");
        assert_eq!(f("out/t.##.exr", 7), "out/t.07.exr");
        assert_eq!(f("f######", 42), "f000042");
        assert_eq!(f("noext", 3), "noext_0003");
    }
}
