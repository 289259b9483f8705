//! A plain RGB texel grid, the storage of every parameterization, and where texel centres sit
//! (the one place where OpenEXR's convention differs from ours).

use glam::{Vec3, Vec4};

/// Where the texel centres of an `n`-texel axis sit in the normalized coordinate s ∈ [0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// Ours: texel i covers [i/n, (i+1)/n], its centre at (i + 0.5)/n.
    Centred,
    /// OpenEXR's (ImfEnvmap): texel i has its centre at i/(n − 1), so the first and last
    /// texels sit exactly on the ends of the range (duplicated seam/edge texels).
    Endpoints,
}

impl Placement {
    /// Continuous texel coordinate of `s` (texel i's centre at coordinate i).
    #[inline]
    pub fn texel_coord(self, s: f32, n: usize) -> f32 {
        match self {
            Placement::Centred => s * n as f32 - 0.5,
            Placement::Endpoints => s * (n.max(2) - 1) as f32,
        }
    }

    /// The texel-coordinate range [x0, x1] that cell `i` of `n` (s ∈ [i/n, (i+1)/n]) covers.
    #[inline]
    pub fn cell_span(self, i: usize, n: usize) -> (f32, f32) {
        (
            self.texel_coord(i as f32 / n as f32, n),
            self.texel_coord((i + 1) as f32 / n as f32, n),
        )
    }

    /// The normalized coordinate of texel coordinate `x` (inverse of [`Self::texel_coord`]).
    #[inline]
    pub fn coord_to_s(self, x: f32, n: usize) -> f32 {
        match self {
            Placement::Centred => (x + 0.5) / n as f32,
            Placement::Endpoints => x / (n.max(2) - 1) as f32,
        }
    }
}

/// A row-major RGB grid (row 0 at the top), stored as RGBA so that a decoded image can be
/// adopted without a copy (alpha is ignored).
#[derive(Clone, Debug)]
pub struct Grid {
    /// Width in texels.
    pub w: usize,
    /// Height in texels.
    pub h: usize,
    /// `w * h` linear RGB values (the fourth channel is ignored).
    pub data: Vec<Vec4>,
}

impl Grid {
    /// A black grid.
    pub fn new(w: usize, h: usize) -> Grid {
        Grid {
            w,
            h,
            data: vec![Vec4::ZERO; w * h],
        }
    }

    /// The texel at column `x`, row `y`.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> Vec3 {
        self.data[y * self.w + x].truncate()
    }

    /// The `w × h` block at (`x0`, `y0`) of an image, RGB only.
    pub fn from_image_rect(
        img: &ibl_image::Image,
        x0: usize,
        y0: usize,
        w: usize,
        h: usize,
    ) -> Grid {
        let mut g = Grid::new(w, h);
        for y in 0..h {
            for x in 0..w {
                g.data[y * w + x] = img.get(x0 + x, y0 + y);
            }
        }
        g
    }

    /// Adopts a whole image's pixels (no copy) with NaN, ±Inf and negative colour channels
    /// replaced by 0, in one parallel pass; returns the grid and how many texels had any.
    pub fn from_image_sanitized(img: ibl_image::Image) -> (Grid, usize) {
        let (w, h) = (img.width, img.height);
        let mut g = Grid {
            w,
            h,
            data: img.pixels,
        };
        let bad = g.sanitize();
        (g, bad)
    }

    /// Replaces NaN, ±Inf and negative channels by 0 and returns how many texels had any.
    pub fn sanitize(&mut self) -> usize {
        use rayon::prelude::*;
        self.data
            .par_chunks_mut(8192)
            .map(|chunk| {
                let mut bad = 0;
                for p in chunk {
                    let t = p.truncate();
                    if !(t.is_finite() && t.min_element() >= 0.0) {
                        bad += 1;
                        let ok = t.is_finite_mask() & t.cmpge(Vec3::ZERO);
                        *p = Vec3::select(ok, t, Vec3::ZERO).extend(p.w);
                    }
                }
                bad
            })
            .sum()
    }

    /// The same texels flipped left-right.
    pub fn flipped_h(&self) -> Grid {
        let mut g = Grid::new(self.w, self.h);
        for y in 0..self.h {
            for x in 0..self.w {
                g.data[y * self.w + x] = self.data[y * self.w + self.w - 1 - x];
            }
        }
        g
    }

    /// The same texels flipped top-bottom.
    pub fn flipped_v(&self) -> Grid {
        let mut g = Grid::new(self.w, self.h);
        for y in 0..self.h {
            g.data[y * self.w..(y + 1) * self.w]
                .copy_from_slice(&self.data[(self.h - 1 - y) * self.w..][..self.w]);
        }
        g
    }

    /// [`Self::bilinear`] where all four texels are inside the grid (`None` elsewhere): the
    /// same arithmetic, in the same order, on whole RGBA texels and without the neighbour
    /// resolution, which is most lookups' cost otherwise.
    #[inline]
    pub fn bilinear_interior(&self, x: f32, y: f32) -> Option<Vec3> {
        // Truncation is the floor for the non-negative coordinates this path takes (and,
        // unlike `floor`, needs no libm call without SSE4.1).
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let (i, j) = (x as usize, y as usize);
        if i >= self.w.saturating_sub(1) || j >= self.h.saturating_sub(1) {
            return None;
        }
        let (fx, fy) = (x - i as f32, y - j as f32);
        let k = j * self.w + i;
        let (r0, r1) = (&self.data[k..k + 2], &self.data[k + self.w..k + self.w + 2]);
        let a = r0[0] * (1.0 - fx) + r0[1] * fx;
        let b = r1[0] * (1.0 - fx) + r1[1] * fx;
        Some((a * (1.0 - fy) + b * fy).truncate())
    }

    /// Asks the CPU to bring the two texel rows that [`Self::bilinear_interior`]`(x, y)`
    /// reads into cache (coordinates outside are clamped to the grid). A hint: it never
    /// faults and changes no value.
    #[inline]
    pub fn prefetch_bilinear(&self, x: f32, y: f32) {
        let (i, j) = (x.max(0.0) as usize, y.max(0.0) as usize);
        let k = j.min(self.h - 1) * self.w + i.min(self.w - 1);
        for p in [k, k + self.w] {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: prefetching is a hint and never faults, whatever the address.
            unsafe {
                use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
                _mm_prefetch::<_MM_HINT_T0>(self.data.as_ptr().wrapping_add(p).cast());
            }
        }
    }

    /// Bilinear interpolation at continuous texel coordinates (texel centres at integers),
    /// with `fetch` resolving out-of-range neighbours (wrapping, clamping, other faces).
    #[inline]
    pub fn bilinear(&self, x: f32, y: f32, fetch: impl Fn(isize, isize) -> Vec3) -> Vec3 {
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (i, j) = (x0 as isize, y0 as isize);
        let a = fetch(i, j) * (1.0 - fx) + fetch(i + 1, j) * fx;
        let b = fetch(i, j + 1) * (1.0 - fx) + fetch(i + 1, j + 1) * fx;
        a * (1.0 - fy) + b * fy
    }
}

/// The largest texel luminance among the texels a bilinear lookup anywhere in the texel
/// coordinate box `xs` × `ys` can blend (clamped to the grid): a sampling weight that is
/// positive wherever such lookups can be, for cells that are not aligned with texels (OpenEXR's
/// placement).
pub fn support_max_luminance(g: &Grid, (x0, x1): (f32, f32), (y0, y1): (f32, f32)) -> f32 {
    let clamp = |v: f32, n: usize| (v.max(0.0) as usize).min(n - 1);
    let (i0, i1) = (clamp(x0.floor(), g.w), clamp(x1.ceil(), g.w));
    let (j0, j1) = (clamp(y0.floor(), g.h), clamp(y1.ceil(), g.h));
    let mut m = 0.0f32;
    for j in j0..=j1 {
        for i in i0..=i1 {
            m = m.max(ibl_core::luminance(g.at(i, j)));
        }
    }
    m
}

/// Weights of the 3×3 texel neighbourhood in the mean of the bilinear interpolant over one
/// texel's cell: the integral of a unit tent over [−½, ½] is ¾ for its own texel and ⅛ for
/// each neighbour, per axis.
const CELL_MEAN_WEIGHTS: [f32; 3] = [0.125, 0.75, 0.125];

/// The mean luminance of the bilinearly filtered map over texel (i, j)'s cell, given a
/// `fetch` that resolves out-of-range neighbours exactly as the lookup does. Importance
/// sampling must follow this, not the texel's own value: a lookup inside a cell blends the
/// neighbours in, so a cell whose texel is black can still see a bright neighbour (a one-texel
/// sun puts 44 % of its filtered energy into the eight cells around it).
#[inline]
pub fn cell_mean_luminance(i: isize, j: isize, fetch: impl Fn(isize, isize) -> Vec3) -> f32 {
    let mut acc = 0.0;
    for (b, wb) in CELL_MEAN_WEIGHTS.iter().enumerate() {
        for (a, wa) in CELL_MEAN_WEIGHTS.iter().enumerate() {
            acc += wa * wb * ibl_core::luminance(fetch(i + a as isize - 1, j + b as isize - 1));
        }
    }
    acc
}
