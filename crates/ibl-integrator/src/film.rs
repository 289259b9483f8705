//! The film: exact per-pixel sample sums while rendering ([`Accumulators`]), and the finished
//! per-pixel averages of radiance (RGB) and coverage (A) they give ([`Film`]).

use crate::accumulator::PixelSum;
use crate::aov::{AovPlanes, AovSums};
use anyhow::{Result, bail};
use ibl_core::Vec4;
use ibl_image::Image;
use ibl_scene::{Aov, AovSet};

/// Tile edge in pixels: small enough to balance load across threads, large enough that
/// scheduling costs nothing.
pub(crate) const TILE: u32 = 16;

/// A finished render: RGB is the mean over the pixel's camera samples (misses contribute
/// their background, 0 for occlusion modes), A the fraction of samples that hit geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major RGBA, top row first.
    pub pixels: Vec<Vec4>,
}

impl Film {
    /// The pixel at column `x`, row `y`.
    pub fn at(&self, x: u32, y: u32) -> Vec4 {
        self.pixels[(y * self.width + x) as usize]
    }

    /// The film as an image for writing.
    pub fn to_image(&self) -> Result<Image> {
        let mut img = Image::new(self.width as usize, self.height as usize)?;
        img.pixels.copy_from_slice(&self.pixels);
        Ok(img)
    }

    /// The film as an image for writing, without copying its pixels.
    pub fn into_image(self) -> Result<Image> {
        Image::from_pixels(self.width as usize, self.height as usize, self.pixels)
    }
}

/// A pixel window of a frame: columns `x0..x1`, rows `y0..y1` (x from the left, y from the
/// top, ends exclusive), in the frame's pixel coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Crop {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// One past the last column.
    pub x1: u32,
    /// One past the last row.
    pub y1: u32,
}

impl Crop {
    /// The whole of a `width`×`height` frame.
    pub fn full(width: u32, height: u32) -> Crop {
        Crop {
            x0: 0,
            y0: 0,
            x1: width,
            y1: height,
        }
    }

    /// Columns in the window.
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }

    /// Rows in the window.
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }

    /// Fails unless the window holds pixels and lies inside a `width`×`height` frame.
    pub fn check_inside(&self, width: u32, height: u32) -> Result<()> {
        if self.x0 >= self.x1 || self.y0 >= self.y1 {
            bail!("crop {self} holds no pixels (it needs X0 < X1 and Y0 < Y1)");
        }
        if self.x1 > width || self.y1 > height {
            bail!("crop {self} lies outside the {width}x{height} frame");
        }
        Ok(())
    }
}

impl std::fmt::Display for Crop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{},{},{}", self.x0, self.y0, self.x1, self.y1)
    }
}

/// A render in progress: every pixel's exact sample sums ([`PixelSum`]) over samples
/// `first..first + spp` of each pixel, for the pixels of a window ([`Crop`]) of a frame (the
/// whole frame unless made by [`Accumulators::window`]). Stored tile by tile (each tile's
/// pixels contiguous, so that tiles are rendered in place in parallel); read and written by
/// pixel coordinates relative to the window.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Accumulators {
    width: u32,
    height: u32,
    spp: u32,
    sums: Vec<PixelSum>,
    /// Where the window lies in the frame, and the frame's size: a window's pixel (x, y) is
    /// the frame's (crop.x0 + x, crop.y0 + y), with that pixel's sample streams.
    crop: Crop,
    frame: (u32, u32),
    /// The first sample index the sums hold (a shard of samples `first..first + spp`).
    first: u32,
    /// The passes' sums, in the same pixel order (`None` without passes: no memory).
    aovs: Option<AovSums>,
}

impl Accumulators {
    /// Empty sums (0 spp) for a `width`×`height` image; an error rather than an abort when
    /// the memory cannot be had.
    pub fn new(width: u32, height: u32) -> Result<Accumulators> {
        if width == 0 || height == 0 {
            bail!("image size {width}x{height} has no pixels");
        }
        let n = width as usize * height as usize;
        let mut sums = Vec::new();
        if sums.try_reserve_exact(n).is_err() {
            bail!(
                "cannot allocate the accumulators of a {width}x{height} image ({} MiB)",
                (n * size_of::<PixelSum>()) >> 20
            );
        }
        sums.resize(n, PixelSum::default());
        Ok(Accumulators {
            width,
            height,
            spp: 0,
            sums,
            crop: Crop::full(width, height),
            frame: (width, height),
            first: 0,
            aovs: None,
        })
    }

    /// The same sums with zero sums of the passes `set` beside them (replacing any): what a
    /// render that writes those passes adds to. The empty set allocates nothing.
    pub fn with_aovs(mut self, set: AovSet) -> Result<Accumulators> {
        self.aovs = if set.is_empty() {
            None
        } else {
            Some(AovSums::new(set, self.sums.len())?)
        };
        Ok(self)
    }

    /// The passes the sums hold.
    pub fn aovs(&self) -> AovSet {
        self.aovs.as_ref().map_or(AovSet::EMPTY, |a| a.layout.set())
    }

    /// The pass sums of pixel (`x`, `y`), channel by channel in the passes' canonical order
    /// (empty without passes).
    pub fn aov_sums(&self, x: u32, y: u32) -> &[i128] {
        let i = self.index(x, y);
        match &self.aovs {
            Some(a) => a.pixel(i),
            None => &[],
        }
    }

    /// The pass sums of pixel (`x`, `y`), mutable (for sums read back from a file or added
    /// from a part).
    pub fn aov_sums_mut(&mut self, x: u32, y: u32) -> &mut [i128] {
        let i = self.index(x, y);
        match self.aovs.as_mut() {
            Some(a) => a.pixel_mut(i),
            None => &mut [],
        }
    }

    /// The finished passes in canonical order: each pixel's pass sums divided by the spp,
    /// rounded once (as the film's), and `shadow` from its catcher sums
    /// ([`crate::CatcherSum::shadow`]); row-major; empty without passes.
    pub fn aov_planes(&self) -> Vec<AovPlanes> {
        let Some(a) = &self.aovs else {
            return Vec::new();
        };
        let order = (0..self.height).flat_map(|y| (0..self.width).map(move |x| self.index(x, y)));
        let mut planes = AovPlanes::finish(a, order, self.spp);
        let set = a.layout.set();
        if set.contains(Aov::Shadow) {
            let at = set.iter().take_while(|&p| p != Aov::Shadow).count();
            let shadow = AovPlanes {
                aov: Aov::Shadow,
                planes: vec![self.shadow_pass()],
            };
            planes.insert(at, shadow);
        }
        planes
    }

    /// Empty sums for the pixels of `crop` of a `width`×`height` frame that will hold samples
    /// `first..` of each pixel (a crop, a shard of a sample range, or both). Fails for a crop
    /// that holds no pixels or leaves the frame.
    pub fn window(width: u32, height: u32, crop: Crop, first: u32) -> Result<Accumulators> {
        crop.check_inside(width, height)?;
        let mut acc = Accumulators::new(crop.width(), crop.height())?;
        acc.crop = crop;
        acc.frame = (width, height);
        acc.first = first;
        Ok(acc)
    }

    /// The window of the frame these sums cover.
    pub fn crop(&self) -> Crop {
        self.crop
    }

    /// The size of the frame the window belongs to.
    pub fn frame_size(&self) -> (u32, u32) {
        self.frame
    }

    /// The first sample index the sums hold.
    pub fn first_sample(&self) -> u32 {
        self.first
    }

    /// The sample indices the sums hold: `first..first + spp`.
    pub fn samples(&self) -> std::ops::Range<u32> {
        self.first..self.first + self.spp
    }

    /// Width in pixels (of the window).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels (of the window).
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Samples per pixel summed so far (every pixel has the same).
    pub fn spp(&self) -> u32 {
        self.spp
    }

    /// Declares how many samples per pixel the sums hold (for sums read back from a file).
    /// Fails if a pixel has more hits (and catcher samples) than that.
    pub fn set_spp(&mut self, spp: u32) -> Result<()> {
        let seen = |p: &PixelSum| u64::from(p.hits) + u64::from(p.catchers);
        if let Some(p) = self.sums.iter().find(|p| seen(p) > u64::from(spp)) {
            bail!(
                "a pixel has {} hits and {} catcher samples out of {spp} samples",
                p.hits,
                p.catchers
            );
        }
        self.spp = spp;
        Ok(())
    }

    /// The sums of pixel (`x`, `y`).
    pub fn get(&self, x: u32, y: u32) -> &PixelSum {
        &self.sums[self.index(x, y)]
    }

    /// Replaces the sums of pixel (`x`, `y`).
    pub fn set(&mut self, x: u32, y: u32, sum: PixelSum) {
        let i = self.index(x, y);
        self.sums[i] = sum;
    }

    /// Adds another set of sums of the same image (same window of the same frame) over a
    /// disjoint range of samples (another pass or shard): exact, so the order of merges does
    /// not matter. The first sample becomes the lower of the two; the caller keeps the ranges
    /// disjoint and together contiguous.
    pub fn merge(&mut self, other: &Accumulators) -> Result<()> {
        if (self.width, self.height) != (other.width, other.height) {
            bail!(
                "cannot merge {}x{} sums into {}x{}",
                other.width,
                other.height,
                self.width,
                self.height
            );
        }
        if (self.crop, self.frame) != (other.crop, other.frame) {
            bail!(
                "cannot merge the sums of crop {} of a {}x{} frame into crop {} of a {}x{} frame",
                other.crop,
                other.frame.0,
                other.frame.1,
                self.crop,
                self.frame.0,
                self.frame.1
            );
        }
        if self.aovs() != other.aovs() {
            bail!(
                "cannot merge sums of passes {} into sums of passes {}",
                other.aovs(),
                self.aovs()
            );
        }
        self.first = self.first.min(other.first);
        let Some(spp) = self.spp.checked_add(other.spp) else {
            bail!("merged sums would exceed {} spp", u32::MAX);
        };
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            a.merge(b);
        }
        if let (Some(a), Some(b)) = (&mut self.aovs, &other.aovs) {
            for (a, b) in a.sums.iter_mut().zip(&b.sums) {
                *a += b;
            }
        }
        self.spp = spp;
        Ok(())
    }

    /// The finished film: each pixel's sums divided by the spp, rounded once.
    pub fn to_film(&self) -> Film {
        let mut pixels = Vec::with_capacity(self.sums.len());
        for y in 0..self.height {
            for x in 0..self.width {
                pixels.push(self.get(x, y).mean(self.spp));
            }
        }
        Film {
            width: self.width,
            height: self.height,
            pixels,
        }
    }

    /// Each tile's pixels, mutable, in the order of [`Accumulators::tiles`].
    #[cfg(test)]
    pub(crate) fn tile_sums_mut(&mut self) -> Vec<&mut [PixelSum]> {
        tile_chunks(&mut self.sums, self.width, self.height, 1)
    }

    /// Each tile's pixel sums and pass sums (empty slices without passes), mutable, in the
    /// order of [`Accumulators::tiles`].
    #[allow(clippy::type_complexity)]
    pub(crate) fn tile_views_mut(&mut self) -> (Vec<&mut [PixelSum]>, Vec<&mut [i128]>) {
        let (w, h) = (self.width, self.height);
        let sums = tile_chunks(&mut self.sums, w, h, 1);
        // (`shadow` alone has no pass sums: its stride is 0.)
        let aovs = match &mut self.aovs {
            Some(a) if a.layout.stride() > 0 => {
                let stride = a.layout.stride();
                tile_chunks(&mut a.sums, w, h, stride)
            }
            _ => sums.iter().map(|_| <&mut [i128]>::default()).collect(),
        };
        (sums, aovs)
    }

    /// Tiles (column, row of tiles), row by row, in storage order.
    pub(crate) fn tiles(&self) -> Vec<(u32, u32)> {
        let (w, h) = (self.width, self.height);
        (0..h.div_ceil(TILE))
            .flat_map(|ty| (0..w.div_ceil(TILE)).map(move |tx| (tx, ty)))
            .collect()
    }

    /// Records that a pass added `n` more samples to every pixel (samples `first + spp..`).
    pub(crate) fn advance_spp(&mut self, n: u32) {
        self.spp += n;
    }

    /// Storage index of pixel (`x`, `y`): bands of `TILE` rows are contiguous, and within a
    /// band each tile's pixels are contiguous, row by row.
    fn index(&self, x: u32, y: u32) -> usize {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside"
        );
        let (w, t) = (self.width as usize, TILE as usize);
        let (x, y) = (x as usize, y as usize);
        let (tx, ty) = (x / t, y / t);
        let band_h = t.min(self.height as usize - ty * t);
        let tile_w = t.min(w - tx * t);
        ty * t * w + tx * t * band_h + (y - ty * t) * tile_w + (x - tx * t)
    }
}

/// The tiles of a `w`×`h` window's per-pixel storage of `per_pixel` values each, in the order
/// of [`Accumulators::tiles`]: bands of `TILE` rows, each cut into its tiles.
fn tile_chunks<T>(v: &mut [T], w: u32, h: u32, per_pixel: usize) -> Vec<&mut [T]> {
    let (w, h, t) = (w as usize, h as usize, TILE as usize);
    v.chunks_mut(t * w * per_pixel)
        .enumerate()
        .flat_map(|(ty, band)| band.chunks_mut(t * t.min(h - ty * t) * per_pixel))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ibl_core::Rgb;

    #[test]
    fn tiles_partition_the_storage_in_index_order() {
        // Sizes with partial tiles on both edges.
        for (w, h) in [(1, 1), (16, 16), (37, 21), (5, 40)] {
            let mut acc = Accumulators::new(w, h).unwrap();
            let tiles = acc.tiles();
            // Mark every pixel through the tile views with its tile number and position.
            {
                let views = acc.tile_sums_mut();
                assert_eq!(views.len(), tiles.len());
                for (k, (view, &(tx, ty))) in views.into_iter().zip(&tiles).enumerate() {
                    let tw = TILE.min(w - tx * TILE);
                    let th = TILE.min(h - ty * TILE);
                    assert_eq!(view.len() as u32, tw * th);
                    for (i, p) in view.iter_mut().enumerate() {
                        let (x, y) = (tx * TILE + i as u32 % tw, ty * TILE + i as u32 / tw);
                        p.hits = k as u32;
                        p.rgb = [x.into(), y.into(), 0];
                    }
                }
            }
            // Read back by coordinates: every pixel was reached exactly once, where index() says.
            for y in 0..h {
                for x in 0..w {
                    let p = acc.get(x, y);
                    assert_eq!(p.rgb, [x.into(), y.into(), 0], "{w}x{h} ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn pass_sums_tile_like_the_pixel_sums() {
        let set = AovSet::parse("albedo,depth").unwrap();
        for (w, h) in [(1, 1), (37, 21), (5, 40)] {
            let mut acc = Accumulators::new(w, h).unwrap().with_aovs(set).unwrap();
            let tiles = acc.tiles();
            {
                let (sums, aovs) = acc.tile_views_mut();
                for ((s, a), &(tx, ty)) in sums.into_iter().zip(aovs).zip(&tiles) {
                    assert_eq!(a.len(), s.len() * 4);
                    let tw = TILE.min(w - tx * TILE);
                    for (i, px) in a.chunks_mut(4).enumerate() {
                        let (x, y) = (tx * TILE + i as u32 % tw, ty * TILE + i as u32 / tw);
                        px.copy_from_slice(&[x.into(), y.into(), 7, -1]);
                    }
                }
            }
            for y in 0..h {
                for x in 0..w {
                    assert_eq!(acc.aov_sums(x, y), [x.into(), y.into(), 7, -1]);
                }
            }
            // The finished planes are row-major, one per channel.
            acc.set_spp(1).unwrap();
            let planes = acc.aov_planes();
            assert_eq!(planes.len(), 2);
            let q = crate::QUANTUM as f32;
            let row_major = |f: fn(u32, u32) -> u32| -> Vec<f32> {
                (0..w * h).map(|i| f(i % w, i / w) as f32 * q).collect()
            };
            assert_eq!(planes[0].planes[0], row_major(|x, _| x));
            assert_eq!(planes[0].planes[1], row_major(|_, y| y));
            assert_eq!(planes[1].planes[0], vec![-q; (w * h) as usize]);
        }
        let none = Accumulators::new(3, 3).unwrap();
        assert!(none.aov_sums(1, 1).is_empty() && none.aov_planes().is_empty());
    }

    #[test]
    fn merging_passes_equals_one_pass() {
        let value = |x: u32, y: u32, i: u32| Rgb::new(x as f32 * 0.1, y as f32, i as f32 * 1e-3);
        let fill = |acc: &mut Accumulators, range: std::ops::Range<u32>| {
            for y in 0..acc.height() {
                for x in 0..acc.width() {
                    let mut p = *acc.get(x, y);
                    for i in range.clone() {
                        p.add(value(x, y, i), (x + i) % 2 == 0);
                    }
                    acc.set(x, y, p);
                }
            }
            acc.set_spp(acc.spp() + range.len() as u32).unwrap();
        };
        let mut whole = Accumulators::new(19, 7).unwrap();
        fill(&mut whole, 0..10);
        let (mut a, mut b) = (
            Accumulators::new(19, 7).unwrap(),
            Accumulators::new(19, 7).unwrap(),
        );
        fill(&mut a, 3..10);
        fill(&mut b, 0..3);
        a.merge(&b).unwrap();
        assert_eq!(a, whole);
        assert_eq!(a.to_film(), whole.to_film());
        assert!(a.merge(&Accumulators::new(7, 19).unwrap()).is_err());
        // More hits than samples is refused.
        assert!(a.set_spp(2).is_err());
    }
}
