//! Shadow catchers, holdouts and the background plate: how the render of synthetic objects is
//! made to sit in a photograph (docs/compositing.md).
//!
//! A camera sample that sees a *catcher* estimates the catcher's direct radiance twice from
//! the same sample stream — so from the same light directions, with the same weights — once
//! with its shadow rays tested against everything (`lit`) and once against the catchers and
//! holdouts alone (`unshadowed`). Their luminances are summed exactly, like the beauty, and
//! the pixel's shadow is Σ lit / Σ unshadowed over its catcher samples: 1 where nothing
//! shadows it, and exactly 1 where no synthetic object blocks any of its rays (the two sums
//! are then the same integers).
//!
//! The film of a compositing scene is the synthetic objects' light premultiplied by an alpha
//! that counts each synthetic sample as 1 and each catcher sample as 1 − shadow (environment
//! and holdout samples 0): laid *over* the plate it gives, per pixel,
//! `objects + plate · (f_env + f_holdout + f_catcher · shadow)` with `f` the fractions of the
//! pixel's samples, which is the beauty with the plate ([`Film::over_plate`]).

use crate::accumulator::{PixelSum, QUANTUM_BITS, mean, quantize};
use crate::direct::Direct;
use crate::film::{Accumulators, Crop, Film};
use anyhow::{Result, bail};
use ibl_core::{SampleStream, Vec3, Vec4, luminance};
use ibl_envmap::EnvSample;
use ibl_image::Image;
use ibl_scene::SurfacePoint;

/// The exact sums of a pixel's catcher samples: the luminance of their direct radiance with
/// and without the synthetic objects, in quanta (as [`PixelSum`]'s RGB; their count is
/// [`PixelSum::catchers`], beside the hits, where it packs without padding).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CatcherSum {
    /// Σ quantize(Y of the radiance, shadow rays tested against everything).
    pub lit: i128,
    /// Σ quantize(Y of the radiance, shadow rays tested against catchers and holdouts only).
    pub unshadowed: i128,
}

impl CatcherSum {
    /// Adds one catcher sample's two luminances.
    #[inline]
    pub fn add(&mut self, lit: f32, unshadowed: f32) {
        self.lit += i128::from(quantize(lit));
        self.unshadowed += i128::from(quantize(unshadowed));
    }

    /// Adds the sums of another, disjoint set of the pixel's samples.
    #[inline]
    pub fn merge(&mut self, other: &CatcherSum) {
        self.lit += other.lit;
        self.unshadowed += other.unshadowed;
    }

    /// Σ lit / Σ unshadowed in [0, 1]; 1 where the pixel has no catcher sample or its
    /// catcher receives no light (nothing to take away), and exactly 1 where the sums agree.
    pub fn shadow64(&self) -> f64 {
        if self.unshadowed <= 0 || self.lit >= self.unshadowed {
            return 1.0;
        }
        (self.lit.max(0) as f64 / self.unshadowed as f64).clamp(0.0, 1.0)
    }

    /// The pixel's `shadow.Y` ([`Self::shadow64`] rounded to f32).
    pub fn shadow(&self) -> f32 {
        self.shadow64() as f32
    }
}

/// A pixel's alpha over `spp` samples: (hits + catcher samples · (1 − shadow)) / spp. Without
/// catcher samples, or where nothing shadows them, it is the integer hits / spp rounded once,
/// as before catchers existed.
pub(crate) fn alpha(p: &PixelSum, spp: u32) -> f32 {
    let shadow = p.catcher.shadow64();
    if p.catchers == 0 || shadow == 1.0 || spp == 0 {
        return mean(i128::from(p.hits) << QUANTUM_BITS, spp);
    }
    let opaque = f64::from(p.hits) + f64::from(p.catchers) * (1.0 - shadow);
    (opaque / f64::from(spp)) as f32
}

/// One camera sample on a catcher: its direct radiance estimated by `lit` (shadow rays
/// against everything) and by `unshadowed` (against the stand-ins) from copies of the same
/// stream, so with the same directions (and the same environment draw `drawn`, when the
/// caller made it); counted in `sum` with the two luminances. Returns the rays traced.
pub(crate) fn shade_catcher(
    lit: &Direct,
    unshadowed: &Direct<'_, true>,
    sp: &SurfacePoint,
    wo: Vec3,
    s: &mut SampleStream,
    drawn: Option<EnvSample>,
    sum: &mut PixelSum,
) -> u32 {
    let mut same = s.clone();
    let (with, a) = lit.shade(sp, wo, s, drawn);
    let (without, b) = unshadowed.shade(sp, wo, &mut same, drawn);
    sum.catchers += 1;
    sum.catcher.add(luminance(with), luminance(without));
    a + b
}

impl Film {
    /// Lays the film *over* `plate` (premultiplied: `film + (1 − A) · plate`, alpha
    /// `1 − (1 − A)(1 − plate A)`), for the film of `crop` of a frame whose size the plate
    /// has. Where the film is transparent (A = 0, RGB 0) the result is the plate exactly.
    pub fn over_plate(&mut self, plate: &Image, crop: Crop) -> Result<()> {
        if (crop.width(), crop.height()) != (self.width, self.height)
            || crop.x1 as usize > plate.width
            || crop.y1 as usize > plate.height
        {
            bail!(
                "the {}x{} plate does not hold crop {crop} of a {}x{} film",
                plate.width,
                plate.height,
                self.width,
                self.height
            );
        }
        for y in 0..self.height {
            for x in 0..self.width {
                let i = (y * self.width + x) as usize;
                let q = (crop.y0 + y) as usize * plate.width + (crop.x0 + x) as usize;
                self.pixels[i] = over(self.pixels[i], plate.pixels[q]);
            }
        }
        Ok(())
    }
}

/// Premultiplied `a` over `b`.
#[inline]
fn over(a: Vec4, b: Vec4) -> Vec4 {
    let t = 1.0 - a.w;
    Vec4::new(
        a.x + t * b.x,
        a.y + t * b.y,
        a.z + t * b.z,
        1.0 - t * (1.0 - b.w),
    )
}

impl Accumulators {
    /// The `shadow.Y` pass, row by row: each pixel's [`CatcherSum::shadow`] (1 where it saw
    /// no catcher).
    pub fn shadow_pass(&self) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.width() as usize * self.height() as usize);
        for y in 0..self.height() {
            for x in 0..self.width() {
                out.push(self.get(x, y).catcher.shadow());
            }
        }
        out
    }

    /// The finished film, laid over `plate` when there is one ([`Film::over_plate`]; the
    /// plate is of the whole frame, and refused if not of its size).
    pub fn to_film_over(&self, plate: Option<&Image>) -> Result<Film> {
        let mut film = self.to_film();
        if let Some(p) = plate {
            let (w, h) = self.frame_size();
            if (p.width, p.height) != (w as usize, h as usize) {
                bail!("the plate is {}x{}, the frame {w}x{h}", p.width, p.height);
            }
            film.over_plate(p, self.crop())?;
        }
        Ok(film)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ibl_core::Rgb;

    #[test]
    fn shadow_is_the_ratio_of_the_exact_sums() {
        let mut c = CatcherSum::default();
        assert_eq!(c.shadow(), 1.0);
        c.add(0.25, 1.0);
        c.add(0.5, 1.0);
        assert_eq!(c.shadow(), 0.375);
        // Unlit catchers are unshadowed; equal sums are exactly 1.
        let mut dark = CatcherSum::default();
        dark.add(0.0, 0.0);
        assert_eq!(dark.shadow(), 1.0);
        let mut same = CatcherSum::default();
        same.add(0.3, 0.3);
        same.add(1.7, 1.7);
        assert_eq!(same.shadow(), 1.0);
        // Merging halves equals summing all.
        let (mut a, mut b) = (CatcherSum::default(), CatcherSum::default());
        a.add(0.25, 1.0);
        b.add(0.5, 1.0);
        a.merge(&b);
        assert_eq!(a, c);
    }

    #[test]
    fn alpha_counts_catchers_by_their_shadow_and_the_plate_shows_through() {
        let mut p = PixelSum::default();
        // 4 samples: one synthetic hit of radiance 0.5, two catcher samples (shadow 0.5),
        // one miss.
        p.add(Rgb::splat(0.5), true);
        p.catchers = 2;
        p.catcher.add(0.0, 1.0);
        p.catcher.add(1.0, 1.0);
        let px = p.mean(4);
        assert_eq!(px, Vec4::new(0.125, 0.125, 0.125, (1.0 + 2.0 * 0.5) / 4.0));
        let plate = Image::from_pixels(1, 1, vec![Vec4::new(0.8, 0.4, 0.2, 1.0)]).unwrap();
        let mut film = Film {
            width: 1,
            height: 1,
            pixels: vec![px],
        };
        film.over_plate(&plate, Crop::full(1, 1)).unwrap();
        // objects + plate · (miss 1/4 + catcher 2/4 · shadow 0.5)
        let want = Vec4::new(0.125 + 0.8 * 0.5, 0.125 + 0.4 * 0.5, 0.125 + 0.2 * 0.5, 1.0);
        assert!((film.pixels[0] - want).abs().max_element() < 1e-7);
        // A transparent pixel is the plate, bit for bit.
        let mut clear = Film {
            width: 1,
            height: 1,
            pixels: vec![Vec4::ZERO],
        };
        clear.over_plate(&plate, Crop::full(1, 1)).unwrap();
        assert_eq!(clear.pixels[0], plate.pixels[0]);
        // A crop reads the plate's pixels of its window; a plate too small is refused.
        let wide = Image::from_pixels(2, 1, vec![Vec4::ONE, plate.pixels[0]]).unwrap();
        let crop = Crop {
            x0: 1,
            y0: 0,
            x1: 2,
            y1: 1,
        };
        let mut c = Film {
            width: 1,
            height: 1,
            pixels: vec![Vec4::ZERO],
        };
        c.over_plate(&wide, crop).unwrap();
        assert_eq!(c.pixels[0], plate.pixels[0]);
        assert!(c.over_plate(&plate, crop).is_err());
    }
}
