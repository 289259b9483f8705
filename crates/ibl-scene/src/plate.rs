//! The background plate: the photograph a render is composited over (`[camera] background`),
//! loaded as linear RGBA at the film's size, for the integrator to draw behind the scene.

use anyhow::{Context, Result};
use ibl_image::Image;
use std::path::Path;

/// A plate ready to draw: linear RGBA, `width × height` of the film.
#[derive(Clone, Debug)]
pub struct Plate {
    /// The pixels, linear (8/16-bit files sRGB-decoded), resized to the film.
    pub image: Image,
    /// What the caller should tell the user (the plate's aspect differs from the film's, so
    /// it was stretched).
    pub warnings: Vec<String>,
}

/// Whether a `pw × ph` image fits a `w × h` film without stretching: the film's size derived
/// from the plate's aspect (as a scene without a full size derives it) is the film's.
fn same_aspect(pw: usize, ph: usize, w: usize, h: usize) -> bool {
    let height_for_w = (w as f64 * ph as f64 / pw as f64).round() as usize;
    let width_for_h = (h as f64 * pw as f64 / ph as f64).round() as usize;
    height_for_w == h || width_for_h == w
}

/// Loads any image the tools read (EXR, HDR, PFM, PNG, JPEG), resizes it to `width × height`
/// by area averaging ([`ibl_image::resize_area`]), and warns when its aspect ratio differs
/// from the film's. Errors name the file.
pub fn load_plate(path: &Path, width: u32, height: u32) -> Result<Plate> {
    let loaded = ibl_image::read(path).context("cannot read the background plate")?;
    let src = loaded.image;
    let (w, h) = (width as usize, height as usize);
    let mut warnings = Vec::new();
    if !same_aspect(src.width, src.height, w, h) {
        warnings.push(format!(
            "{}: the background plate is {}x{} (aspect {:.4}), the film {w}x{h} (aspect {:.4}): the plate is stretched to fit",
            path.display(),
            src.width,
            src.height,
            src.width as f64 / src.height as f64,
            w as f64 / h as f64
        ));
    }
    let image = ibl_image::resize_area(&src, w, h)
        .with_context(|| format!("{}: cannot resize the background plate", path.display()))?;
    Ok(Plate { image, warnings })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec4;

    #[test]
    fn plates_load_linear_at_the_film_size() {
        let dir = tempfile::tempdir().unwrap();
        // A 8×4 PNG of two halves: sRGB code 188 (left) and 0 (right).
        let mut src = Image::new(8, 4).unwrap();
        let left = ibl_core::color::srgb8_to_linear_table()[188];
        for (k, p) in src.pixels.iter_mut().enumerate() {
            *p = if k % 8 < 4 {
                Vec4::new(left, left, left, 1.0)
            } else {
                Vec4::W
            };
        }
        let png = dir.path().join("plate.png");
        ibl_image::write(&png, &src, &Default::default()).unwrap();
        let plate = load_plate(&png, 4, 2).unwrap();
        assert!(plate.warnings.is_empty());
        // 2×2 box means of the decoded (linear) codes.
        assert_eq!(plate.image.pixels[0], Vec4::new(left, left, left, 1.0));
        assert_eq!(plate.image.pixels[3], Vec4::W);
        // A 3×3 film: stretched, and said so.
        let square = load_plate(&png, 3, 3).unwrap();
        assert!(
            square.warnings[0].contains("plate.png"),
            "{:?}",
            square.warnings
        );
        assert!(square.warnings[0].contains("stretched"));
        // Unreadable: the error names the file.
        let bad = dir.path().join("bad.jpg");
        std::fs::write(&bad, b"not a jpeg").unwrap();
        let e = format!("{:#}", load_plate(&bad, 4, 2).unwrap_err());
        assert!(
            e.contains("bad.jpg") && e.contains("background plate"),
            "{e}"
        );
        assert!(same_aspect(6000, 4000, 768, 512) && same_aspect(6000, 4000, 100, 67));
        assert!(!same_aspect(6000, 4000, 512, 512));
    }
}
