//! Latitude-longitude (equirectangular) maps, as OpenEXR defines them.
//!
//! φ = atan2(d.x, d.z), u = 0.5 − φ/(2π), v = acos(d.y)/π: the image centre is +Z, u = 1/4 is
//! +X, u = 3/4 is −X, the top row is +Y. Lookups wrap in φ and continue across the poles (the
//! neighbour of a pole row is the same row half a turn away), so no seam or pole pinch shows.

use crate::grid::{Grid, Placement};
use glam::{Vec2, Vec3};
use ibl_core::{INV_PI, PI, trig};
use std::f32::consts::TAU;

/// Normalized lat-long coordinates (u, v) ∈ [0, 1)×[0, 1] of a unit direction.
#[inline]
pub fn dir_to_uv(d: Vec3) -> Vec2 {
    let phi = trig::atan2(d.x, d.z);
    let mut u = 0.5 - phi * (1.0 / TAU);
    if u >= 1.0 {
        u -= 1.0;
    }
    if u < 0.0 {
        u += 1.0;
    }
    Vec2::new(u.min(ibl_core::ONE_MINUS_EPSILON), trig::acos(d.y) * INV_PI)
}

/// [`dir_to_uv`] and the [`jacobian`] there, with sin θ = √(x² + z²) of the (unit)
/// direction: a square root beside the inverse trig rather than a sine after it (the pdf of a
/// direction is on the renderer's critical path), accurate to a few ulps at every θ. Not from
/// y: near a pole y = cos θ rounds to within an ulp of ±1, so √((1 − y)(1 + y)) loses its
/// digits (a relative error of ~3·10⁻⁸/sin²θ) and is 0 for θ below ~3·10⁻⁴, where the
/// sampler still draws directions of positive pdf.
#[inline]
pub fn dir_to_uv_jacobian(d: Vec3) -> (Vec2, f32) {
    let sin_theta = (d.x * d.x + d.z * d.z).sqrt();
    (dir_to_uv(d), 2.0 * PI * PI * sin_theta)
}

/// The unit direction of lat-long coordinates (u, v).
#[inline]
pub fn uv_to_dir(uv: Vec2) -> Vec3 {
    uv_to_dir_jacobian(uv).0
}

/// [`uv_to_dir`] and [`jacobian`] together, sharing sin θ (what the sampler needs).
#[inline]
pub fn uv_to_dir_jacobian(uv: Vec2) -> (Vec3, f32) {
    // φ = (0.5 − u)·2π and θ = v·π, in half turns.
    let (st, ct) = trig::sin_cos_pi(uv.y);
    let (sp, cp) = trig::sin_cos_pi(1.0 - 2.0 * uv.x);
    (Vec3::new(st * sp, ct, st * cp), 2.0 * PI * PI * st)
}

/// dω / d(u, v) = 2π² sin θ.
#[inline]
pub fn jacobian(uv: Vec2) -> f32 {
    2.0 * PI * PI * trig::sin_cos_pi(uv.y).0
}

/// Exact solid angle of the cell [u0, u1] × [v0, v1].
#[inline]
pub fn cell_solid_angle(u0: f32, u1: f32, v0: f32, v1: f32) -> f32 {
    let (v0, v1) = (v0 as f64, v1 as f64);
    (std::f64::consts::TAU
        * (u1 - u0) as f64
        * ((std::f64::consts::PI * v0).cos() - (std::f64::consts::PI * v1).cos())) as f32
}

/// A lat-long map: a 2:1 grid and its texel placement.
#[derive(Clone, Debug)]
pub struct LatLong {
    /// The texels.
    pub grid: Grid,
    /// Ours or OpenEXR's texel centres.
    pub placement: Placement,
}

impl LatLong {
    /// Mean filtered luminance over texel (i, j)'s cell (centred placement), for sampling.
    pub fn cell_mean_luminance(&self, i: usize, j: usize) -> f32 {
        crate::grid::cell_mean_luminance(i as isize, j as isize, |a, b| self.fetch(a, b))
    }

    /// A filtered-sampling weight for cell (i, j) of a map with OpenEXR's texel placement,
    /// where cells and texels do not line up: the brightest texel a lookup in the cell can
    /// blend (see [`crate::grid::support_max_luminance`]).
    pub fn cell_support_luminance(&self, i: usize, j: usize) -> f32 {
        let p = self.placement;
        crate::grid::support_max_luminance(
            &self.grid,
            p.cell_span(i, self.grid.w),
            p.cell_span(j, self.grid.h),
        )
    }

    /// [`Self::cell_mean_luminance`] of every texel of row `j` (centred placement): the
    /// separable 3×3 kernel as one vertical blend of three rows (reflected across the poles
    /// like the lookup) and one horizontal blend wrapping in φ.
    pub fn row_mean_luminance(&self, j: usize, out: &mut [f32]) {
        let w = self.grid.w;
        // The three rows as slices, each with the column shift `fetch` applies to it.
        let row = |j: isize| {
            let (r, shift) = self.across_pole(j);
            (&self.grid.data[r * w..(r + 1) * w], shift as usize)
        };
        let j = j as isize;
        let ((above, sa), (mid, _), (below, sb)) = (row(j - 1), row(j), row(j + 1));
        let lum = |r: &[glam::Vec4], i: usize, shift: usize| {
            let i = i + shift;
            ibl_core::luminance(r[if i >= w { i - w } else { i }].truncate())
        };
        let col: Vec<f32> = (0..w)
            .map(|i| 0.125 * lum(above, i, sa) + 0.75 * lum(mid, i, 0) + 0.125 * lum(below, i, sb))
            .collect();
        for i in 0..w {
            let (l, r) = (col[(i + w - 1) % w], col[(i + 1) % w]);
            out[i] = 0.125 * l + 0.75 * col[i] + 0.125 * r;
        }
    }

    /// Where row `j` of the centred placement really is: rows past a pole are the rows
    /// mirrored across it, half a turn round. Returns (row in the grid, columns to shift by).
    #[inline]
    fn across_pole(&self, j: isize) -> (usize, isize) {
        let (w, h) = (self.grid.w as isize, self.grid.h as isize);
        let (j, shift) = if j < 0 {
            (-1 - j, w / 2)
        } else if j >= h {
            (2 * h - 1 - j, w / 2)
        } else {
            (j, 0)
        };
        (j.clamp(0, h - 1) as usize, shift)
    }

    /// The texel at (i, j) with i wrapped in φ and j reflected across the poles.
    #[inline]
    fn fetch(&self, i: isize, j: isize) -> Vec3 {
        let (w, h) = (self.grid.w as isize, self.grid.h as isize);
        match self.placement {
            Placement::Centred => {
                let (j, shift) = self.across_pole(j);
                let i = i + shift;
                // At most one and a half turns out of range: wrap without a division.
                let i = if i < 0 {
                    i + w
                } else if i >= w {
                    i - w
                } else {
                    i
                };
                let i = if i >= w { i - w } else { i };
                self.grid.at(i.clamp(0, w - 1) as usize, j)
            }
            // The first and last columns coincide and the end rows are the poles: clamping
            // is exact.
            Placement::Endpoints => self
                .grid
                .at(i.clamp(0, w - 1) as usize, j.clamp(0, h - 1) as usize),
        }
    }

    /// Bilinearly filtered radiance arriving from map direction `d`.
    #[inline]
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        self.lookup_uv(dir_to_uv(d))
    }

    /// Asks the CPU to bring what [`Self::lookup_uv`]`(uv)` reads into cache (a hint).
    #[inline]
    pub fn prefetch_uv(&self, uv: Vec2) {
        let x = self.placement.texel_coord(uv.x, self.grid.w);
        let y = self.placement.texel_coord(uv.y, self.grid.h);
        self.grid.prefetch_bilinear(x, y);
    }

    /// Bilinearly filtered radiance at lat-long coordinates `uv`.
    // Always inlined, with the edge case out of line: the interior lookup is a few loads and
    // vector operations, which a batch's lanes then overlap (measured: docs/speed.md).
    #[inline(always)]
    pub fn lookup_uv(&self, uv: Vec2) -> Vec3 {
        let x = self.placement.texel_coord(uv.x, self.grid.w);
        let y = self.placement.texel_coord(uv.y, self.grid.h);
        match self.grid.bilinear_interior(x, y) {
            Some(v) => v,
            None => self.lookup_edge(x, y),
        }
    }

    /// [`Self::lookup_uv`] at texel coordinates next to the map's edges or seams.
    #[cold]
    #[inline(never)]
    fn lookup_edge(&self, x: f32, y: f32) -> Vec3 {
        self.grid.bilinear(x, y, |i, j| self.fetch(i, j))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_means_are_the_cell_means() {
        // Every row, poles and seam included, on even and odd widths and a one-row map.
        for (w, h) in [(8usize, 4usize), (6, 3), (5, 2), (2, 1)] {
            let mut grid = Grid::new(w, h);
            for (k, t) in grid.data.iter_mut().enumerate() {
                let x = ibl_core::hash::hash_u32(k as u32) as f32 / u32::MAX as f32;
                *t = glam::Vec4::new(x, 1.0 - x, x * x * 10.0, 0.0);
            }
            let map = LatLong {
                grid,
                placement: Placement::Centred,
            };
            let mut row = vec![0.0; w];
            for j in 0..h {
                map.row_mean_luminance(j, &mut row);
                for (i, &r) in row.iter().enumerate() {
                    let c = map.cell_mean_luminance(i, j);
                    assert!(
                        (r - c).abs() <= 1e-6 * c.abs().max(1.0),
                        "{w}×{h} ({i}, {j}): {r} vs {c}"
                    );
                }
            }
        }
    }

    #[test]
    fn direction_jacobian_is_the_sine_of_the_polar_angle() {
        // Against the f64 sine of the polar angle of the f32 direction's own point d/|d|
        // (√(x² + z²)/|d|), to 1e-6 relative at every θ: the first and last steps are within
        // 10⁻⁶ rad of the poles, where the f32 y is 1 or −1 and says nothing of θ.
        let n = 20_000;
        for k in 0..=n {
            let theta = match k {
                0 => 1e-6,
                k if k == n => std::f64::consts::PI - 1e-6,
                k => std::f64::consts::PI * k as f64 / n as f64,
            };
            let phi = 0.37 + k as f64 * 0.01;
            let d = Vec3::new(
                (theta.sin() * phi.sin()) as f32,
                theta.cos() as f32,
                (theta.sin() * phi.cos()) as f32,
            );
            let (uv, jac) = dir_to_uv_jacobian(d);
            assert_eq!(uv, dir_to_uv(d));
            let (x, y, z) = (d.x as f64, d.y as f64, d.z as f64);
            let sin = (x * x + z * z).sqrt() / (x * x + y * y + z * z).sqrt();
            let exact = 2.0 * std::f64::consts::PI.powi(2) * sin;
            assert!(
                (jac as f64 - exact).abs() <= 1e-6 * exact,
                "θ = {theta}: {jac} vs {exact}"
            );
        }
        assert_eq!(dir_to_uv_jacobian(Vec3::Y).1, 0.0);
        assert_eq!(dir_to_uv_jacobian(Vec3::NEG_Y).1, 0.0);
    }
}
