//! How a PNG shows the render: the tone curve (`--tonemap`) and straight alpha (`--alpha`),
//! checked against the output format and the scene before anything is loaded or rendered.

use anyhow::{Result, bail};
use ibl_image::Tonemap;
use ibl_scene::{Mode, Scene};
use std::path::Path;

/// The display options for the output image.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Display {
    /// The tone curve after the exposure.
    pub tonemap: Tonemap,
    /// RGBA PNG with straight alpha.
    pub alpha: bool,
}

/// The display options from the flags, refused for outputs they cannot apply to: the curve
/// and the alpha are a PNG's (float outputs keep the radiometric values, and EXR always
/// holds A).
pub fn from_flags(tonemap: Option<&str>, alpha: bool, output: &Path) -> Result<Display> {
    let is_png = output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let tonemap = match tonemap {
        Some(t) if !is_png => bail!(
            "--tonemap {t}: tone curves apply to PNG output only ({} keeps linear values)",
            output.display()
        ),
        Some(t) => t.parse::<Tonemap>()?,
        None => Tonemap::Clamp,
    };
    if alpha && !is_png {
        bail!(
            "--alpha: applies to PNG output only ({}: EXR always holds A; .hdr and .pfm cannot)",
            output.display()
        );
    }
    Ok(Display { tonemap, alpha })
}

/// Whether camera rays that miss add no colour to the film, so that its coverage A can cut
/// it out: AO and RO, a hidden environment, or a scene that composites (a plate, catchers or
/// holdouts, where misses are transparent). Otherwise, in direct mode, a miss sees the
/// environment, whose light is then in the pixel's colour while A counts only the hits.
pub fn misses_are_transparent(scene: &Scene, mode: Mode) -> bool {
    mode != Mode::Direct
        || scene.environment.hide
        || scene.has_stand_ins()
        || scene.background.is_some()
}

impl Display {
    /// The display with alpha turned on for a PNG `output` of a scene with shadow catchers or
    /// holdouts (`stand_ins`: their cut-out is the point of the render).
    pub fn with_stand_ins(self, stand_ins: bool, output: &Path) -> Display {
        let is_png = output
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        Display {
            alpha: self.alpha || (is_png && stand_ins),
            ..self
        }
    }
}

/// The display for `scene`: alpha turned on as [`Display::with_stand_ins`] says, and
/// `--alpha` refused where the film cannot be cut out ([`misses_are_transparent`]).
pub fn for_scene(display: Display, scene: &Scene, mode: Mode, output: &Path) -> Result<Display> {
    if display.alpha && !misses_are_transparent(scene, mode) {
        bail!(
            "--alpha: {}: the visible environment is in every pixel's colour, so it cannot be cut out; set [environment] hide = true (or render --mode ao/ro)",
            scene.source.display()
        );
    }
    Ok(display.with_stand_ins(scene.has_stand_ins(), output))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_apply_to_png_only() {
        let png = Path::new("out.png");
        assert_eq!(from_flags(None, false, png).unwrap(), Display::default());
        let d = from_flags(Some("agx"), true, png).unwrap();
        assert_eq!((d.tonemap, d.alpha), (Tonemap::Agx, true));
        let e = from_flags(Some("aces"), false, Path::new("out.exr")).unwrap_err();
        assert!(e.to_string().contains("--tonemap aces") && e.to_string().contains("out.exr"));
        let e = from_flags(None, true, Path::new("out.hdr")).unwrap_err();
        assert!(e.to_string().contains("--alpha") && e.to_string().contains("out.hdr"));
        assert!(from_flags(Some("reinhard"), false, png).is_err());
    }
}
