//! Disc-shaped parameterizations (mirror ball, angular map): the image, where the disc sits in
//! it, and the radial law θ(r). Lookups ignore texels whose centres fall outside the disc, so
//! the background around a photographed ball never bleeds into the rim.

use crate::grid::Grid;
use crate::{angular, mirror_ball};
use glam::{Vec2, Vec3, Vec4};

/// Below this x² + y² of a direction (within ~1e-6 of ±Z) the orthographic ball's projection
/// takes the general path: the closed form divides by it.
const ORTHO_MIN_L2: f32 = 1e-12;

/// How the image radius r ∈ [0, 1] of the disc maps to the angle θ from +Z.
#[derive(Clone, Debug)]
pub enum Radial {
    /// Orthographic mirror ball: θ = 2 asin r.
    MirrorBall,
    /// Angular map: θ = π r.
    Angular,
    /// Tabulated θ at r = k/n, linear in between (perspective mirror ball).
    Table(Vec<f32>),
}

impl Radial {
    /// θ(r).
    pub fn theta(&self, r: f32) -> f32 {
        match self {
            Radial::MirrorBall => mirror_ball::theta_ortho(r),
            Radial::Angular => angular::theta(r),
            Radial::Table(t) => {
                let n = t.len() - 1;
                let x = r.clamp(0.0, 1.0) * n as f32;
                let k = (x as usize).min(n - 1);
                t[k] + (t[k + 1] - t[k]) * (x - k as f32)
            }
        }
    }

    /// The largest θ the disc shows.
    pub fn theta_max(&self) -> f32 {
        match self {
            Radial::Table(t) => *t.last().expect("non-empty table"),
            _ => ibl_core::PI,
        }
    }

    /// r(θ), or `None` beyond [`Self::theta_max`].
    pub fn rho(&self, theta: f32) -> Option<f32> {
        match self {
            Radial::MirrorBall => Some(mirror_ball::rho_ortho(theta)),
            Radial::Angular => Some(angular::rho(theta)),
            Radial::Table(t) => {
                if theta > *t.last().expect("non-empty table") {
                    return None;
                }
                let n = t.len() - 1;
                let k = t.partition_point(|&x| x <= theta).clamp(1, n) - 1;
                let span = t[k + 1] - t[k];
                let f = if span > 0.0 {
                    (theta - t[k]) / span
                } else {
                    0.0
                };
                Some((k as f32 + f.clamp(0.0, 1.0)) / n as f32)
            }
        }
    }

    /// dω/dA on the unit disc at radius r: sin θ · θ'(r) / r.
    pub fn area_jacobian(&self, r: f32) -> f32 {
        match self {
            Radial::MirrorBall => 4.0,
            Radial::Angular => {
                if r < 1e-4 {
                    ibl_core::PI * ibl_core::PI
                } else {
                    ibl_core::PI * (ibl_core::PI * r).sin() / r
                }
            }
            Radial::Table(t) => {
                let n = t.len() - 1;
                let x = r.clamp(0.0, 1.0) * n as f32;
                let k = (x as usize).min(n - 1);
                let slope = (t[k + 1] - t[k]) * n as f32;
                if r < 1e-4 {
                    slope * slope
                } else {
                    self.theta(r).sin() * slope / r
                }
            }
        }
    }
}

/// Area of {0 ≤ a ≤ x, 0 ≤ b ≤ y, a² + b² ≤ 1} for x, y ≥ 0.
fn quadrant_area(x: f64, y: f64) -> f64 {
    let (x, y) = (x.min(1.0), y.min(1.0));
    if x * x + y * y <= 1.0 {
        return x * y;
    }
    let h = |a: f64| 0.5 * (a * (1.0 - a * a).max(0.0).sqrt() + a.clamp(-1.0, 1.0).asin());
    let a_star = (1.0 - y * y).max(0.0).sqrt();
    y * a_star + h(x) - h(a_star)
}

/// Exact area of the rectangle [x0, x1] × [y0, y1] inside the unit disc.
pub fn rect_disc_area(x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    let g = |x: f64, y: f64| x.signum() * y.signum() * quadrant_area(x.abs(), y.abs());
    (g(x1, y1) - g(x0, y1) - g(x1, y0) + g(x0, y0)).max(0.0)
}

/// A disc map: the image, the disc's centre and radius in pixels, and its radial law.
#[derive(Clone, Debug)]
pub struct Disc {
    /// The texels.
    pub grid: Grid,
    /// Disc centre in pixel coordinates (texel i spans [i, i + 1]).
    pub centre: Vec2,
    /// Disc radius in pixels.
    pub radius: f32,
    /// θ(r).
    pub radial: Radial,
}

impl Disc {
    /// Unit-disc coordinates (y up) of normalized image coordinates st ∈ [0, 1]².
    #[inline]
    pub fn st_to_xy(&self, st: Vec2) -> Vec2 {
        let p = st * Vec2::new(self.grid.w as f32, self.grid.h as f32);
        Vec2::new(p.x - self.centre.x, self.centre.y - p.y) / self.radius
    }

    /// Normalized image coordinates of unit-disc coordinates.
    #[inline]
    pub fn xy_to_st(&self, xy: Vec2) -> Vec2 {
        let p = Vec2::new(
            self.centre.x + xy.x * self.radius,
            self.centre.y - xy.y * self.radius,
        );
        p / Vec2::new(self.grid.w as f32, self.grid.h as f32)
    }

    /// The direction seen at unit-disc point `xy`, `None` outside the disc.
    #[inline]
    pub fn xy_to_dir(&self, xy: Vec2) -> Option<Vec3> {
        let r = xy.length();
        if r > 1.0 {
            return None;
        }
        let theta = self.radial.theta(r);
        let (s, c) = theta.sin_cos();
        if r <= 0.0 {
            return Some(Vec3::Z);
        }
        Some(Vec3::new(s * xy.x / r, s * xy.y / r, c))
    }

    /// The unit-disc point showing direction `d`, `None` in the blind cone beyond θ_max.
    #[inline]
    pub fn dir_to_xy(&self, d: Vec3) -> Option<Vec2> {
        if let Radial::MirrorBall = self.radial {
            // r² = sin²(θ/2) = (1 − cos θ)/2 and the azimuth is that of (x, y): one root, no
            // trigonometry (the conversion's inner loop). Both factors are well conditioned
            // near −Z, where 1 + cos θ (and acos) would cancel.
            let l2 = d.x * d.x + d.y * d.y;
            if l2 > ORTHO_MIN_L2 {
                let xy = Vec2::new(d.x, d.y) * ((1.0 - d.z) / (2.0 * l2)).sqrt();
                let r2 = xy.length_squared();
                return Some(if r2 > 1.0 { xy / r2.sqrt() } else { xy });
            }
        }
        let theta = d.z.clamp(-1.0, 1.0).acos();
        let r = self.radial.rho(theta)?;
        let l = (d.x * d.x + d.y * d.y).sqrt();
        if l <= 0.0 {
            return Some(Vec2::new(r, 0.0));
        }
        Some(Vec2::new(d.x, d.y) * (r / l))
    }

    /// dω / d(st) at `st` (st in normalized image coordinates).
    #[inline]
    pub fn jacobian(&self, st: Vec2) -> f32 {
        let r = self.st_to_xy(st).length();
        let scale = self.grid.w as f32 * self.grid.h as f32 / (self.radius * self.radius);
        self.radial.area_jacobian(r) * scale
    }

    /// Area (in st units) of texel (i, j)'s square inside the disc.
    pub fn texel_area_in_disc(&self, i: usize, j: usize) -> f32 {
        let r = self.radius as f64;
        let (cx, cy) = (self.centre.x as f64, self.centre.y as f64);
        let x0 = (i as f64 - cx) / r;
        let x1 = (i as f64 + 1.0 - cx) / r;
        let y0 = (cy - j as f64 - 1.0) / r;
        let y1 = (cy - j as f64) / r;
        let a = rect_disc_area(x0, x1, y0, y1);
        (a * r * r / (self.grid.w as f64 * self.grid.h as f64)) as f32
    }

    /// Whether texel (i, j)'s centre lies inside the disc (only those texels carry data).
    #[inline]
    fn texel_valid(&self, i: isize, j: isize) -> bool {
        if i < 0 || j < 0 || i >= self.grid.w as isize || j >= self.grid.h as isize {
            return false;
        }
        let p = Vec2::new(
            i as f32 + 0.5 - self.centre.x,
            self.centre.y - j as f32 - 0.5,
        );
        p.length_squared() <= self.radius * self.radius
    }

    /// A sampling weight for texel (i, j)'s cell that is positive wherever
    /// [`Self::lookup_xy`] can see light in it: inside the disc, the mean of the bilinear
    /// interpolant over the cell (3×3 kernel, texels outside the disc count as black); in the
    /// rim band, where the lookup renormalizes over fewer texels and may be pulled up to two
    /// texels inward, at least the brightest valid texel within two texels. Cells outside the
    /// disc weigh 0.
    pub fn cell_filtered_luminance(&self, i: usize, j: usize) -> f32 {
        if self.texel_area_in_disc(i, j) <= 0.0 {
            return 0.0;
        }
        let (i, j) = (i as isize, j as isize);
        let lum = |a: isize, b: isize| {
            if self.texel_valid(a, b) {
                ibl_core::luminance(self.grid.at(a as usize, b as usize))
            } else {
                0.0
            }
        };
        let mean = crate::grid::cell_mean_luminance(i, j, |a, b| Vec3::splat(lum(a, b)));
        let mut rim = false;
        let mut brightest = 0.0f32;
        for b in j - 2..=j + 2 {
            for a in i - 2..=i + 2 {
                rim |= !self.texel_valid(a, b);
                brightest = brightest.max(lum(a, b));
            }
        }
        if rim { mean.max(brightest) } else { mean }
    }

    /// Bilinear lookup at unit-disc point `xy`, renormalized over the texels inside the disc.
    pub fn lookup_xy(&self, xy: Vec2) -> Vec3 {
        // Well inside the disc all four texels are valid (their centres lie within √2 texels
        // of the point): the plain bilinear blend, without the per-texel disc tests.
        if xy.length_squared() * self.radius * self.radius <= self.interior_r2() {
            let x = self.centre.x + xy.x * self.radius - 0.5;
            let y = self.centre.y - xy.y * self.radius - 0.5;
            if let Some(v) = self.grid.bilinear_interior(x, y) {
                return v;
            }
        }
        for shrink in [
            1.0,
            1.0 - 1.0 / self.radius.max(1.0),
            1.0 - 2.0 / self.radius.max(1.0),
        ] {
            let st = self.xy_to_st(xy * shrink);
            let x = st.x * self.grid.w as f32 - 0.5;
            let y = st.y * self.grid.h as f32 - 0.5;
            let (x0, y0) = (x.floor(), y.floor());
            let (fx, fy) = (x - x0, y - y0);
            let (i, j) = (x0 as isize, y0 as isize);
            let mut acc = Vec3::ZERO;
            let mut wsum = 0.0;
            for (di, dj, w) in [
                (0, 0, (1.0 - fx) * (1.0 - fy)),
                (1, 0, fx * (1.0 - fy)),
                (0, 1, (1.0 - fx) * fy),
                (1, 1, fx * fy),
            ] {
                if w > 0.0 && self.texel_valid(i + di, j + dj) {
                    acc += self.grid.at((i + di) as usize, (j + dj) as usize) * w;
                    wsum += w;
                }
            }
            if wsum > 1e-4 {
                return acc / wsum;
            }
        }
        // A disc smaller than a texel: the nearest texel.
        let st = self.xy_to_st(Vec2::ZERO);
        let i = ((st.x * self.grid.w as f32) as usize).min(self.grid.w - 1);
        let j = ((st.y * self.grid.h as f32) as usize).min(self.grid.h - 1);
        self.grid.at(i, j)
    }

    /// [`Self::lookup`] of four directions given by their coordinates (lane l is direction
    /// (dx[l], dy[l], dz[l])), bit for bit: the orthographic ball's projection ([`Self::dir_to_xy`])
    /// runs on all four lanes at once (one vector square root and division instead of four), then
    /// each lane takes [`Self::lookup_xy`]'s interior bilinear blend, or the scalar path where
    /// that does not apply. What a conversion's supersampling loop calls.
    #[inline]
    pub fn lookup_x4(&self, dx: Vec4, dy: Vec4, dz: Vec4) -> [Vec3; 4] {
        let l2 = dx * dx + dy * dy;
        if !matches!(self.radial, Radial::MirrorBall) || !l2.cmpgt(Vec4::splat(ORTHO_MIN_L2)).all()
        {
            return std::array::from_fn(|l| self.lookup(Vec3::new(dx[l], dy[l], dz[l])));
        }
        // The same operations as `dir_to_xy` and `lookup_xy`, in the same order, lane-wise
        // (IEEE division and square root round the same in a vector register).
        let f = ((Vec4::ONE - dz) / (Vec4::splat(2.0) * l2)).sqrt();
        let (mut x, mut y) = (dx * f, dy * f);
        let mut r2 = x * x + y * y;
        let over = r2.cmpgt(Vec4::ONE);
        if over.any() {
            let s = r2.sqrt();
            x = Vec4::select(over, x / s, x);
            y = Vec4::select(over, y / s, y);
            r2 = Vec4::select(over, x * x + y * y, r2);
        }
        let r = self.radius;
        let inner = (r2 * r * r).cmple(Vec4::splat(self.interior_r2()));
        let px = (Vec4::splat(self.centre.x) + x * r) - Vec4::splat(0.5);
        let py = (Vec4::splat(self.centre.y) - y * r) - Vec4::splat(0.5);
        std::array::from_fn(|l| {
            if inner.test(l)
                && let Some(v) = self.grid.bilinear_interior(px[l], py[l])
            {
                return v;
            }
            self.lookup_xy(Vec2::new(x[l], y[l]))
        })
    }

    /// The bound on |xy|²·radius² within which all four texels of a bilinear lookup lie
    /// inside the disc (their centres are within √2 texels of the point).
    #[inline]
    fn interior_r2(&self) -> f32 {
        (self.radius - 1.5).max(0.0).powi(2)
    }

    /// Filtered radiance from direction `d`; the blind cone (perspective balls) takes the
    /// nearest data, the rim.
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        let xy = self.dir_to_xy(d).unwrap_or_else(|| {
            let l = (d.x * d.x + d.y * d.y).sqrt();
            if l > 0.0 {
                Vec2::new(d.x, d.y) / l
            } else {
                Vec2::X
            }
        });
        self.lookup_xy(xy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_disc_areas_are_exact() {
        assert!((rect_disc_area(-1.0, 1.0, -1.0, 1.0) - std::f64::consts::PI).abs() < 1e-12);
        assert!((rect_disc_area(0.0, 1.0, 0.0, 1.0) - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!((rect_disc_area(-0.1, 0.2, 0.3, 0.4) - 0.03).abs() < 1e-12);
        assert_eq!(rect_disc_area(1.0, 2.0, 1.0, 2.0), 0.0);
        // A strip x ∈ [0.5, 1]: ∫ 2√(1−x²) dx.
        let h = |a: f64| a * (1.0 - a * a).sqrt() + a.asin();
        assert!((rect_disc_area(0.5, 1.0, -1.0, 1.0) - (h(1.0) - h(0.5))).abs() < 1e-12);
    }

    #[test]
    fn four_lane_lookups_are_the_scalar_lookups_bit_for_bit() {
        // A small noisy disc off-centre in its image, so that lanes hit the interior, the rim
        // band, the renormalized rim, ±Z and the blind spot behind the ball.
        let mut grid = Grid::new(37, 29);
        for (k, t) in grid.data.iter_mut().enumerate() {
            let x = ibl_core::hash::hash_u32(k as u32) as f32 / u32::MAX as f32;
            *t = glam::Vec4::new(x, 1.0 - x, 3.0 * x * x, 1.0);
        }
        for radial in [Radial::MirrorBall, Radial::Angular] {
            let disc = Disc {
                grid: grid.clone(),
                centre: Vec2::new(18.3, 14.1),
                radius: 13.7,
                radial,
            };
            let mut dirs: Vec<Vec3> = (0..4000u32)
                .map(|k| {
                    let u = |s: u32| ibl_core::hash::hash_u32(4 * k + s) as f32 / u32::MAX as f32;
                    let z = 1.0 - 2.0 * u(0).powf(if k % 2 == 0 { 1.0 } else { 8.0 });
                    let phi = std::f32::consts::TAU * u(1);
                    let s = (1.0 - z * z).max(0.0).sqrt();
                    Vec3::new(s * phi.cos(), s * phi.sin(), z)
                })
                .collect();
            dirs.extend([Vec3::Z, -Vec3::Z, Vec3::new(1e-7, 0.0, 1.0), Vec3::X]);
            for q in dirs.chunks_exact(4) {
                let lane = |f: fn(&Vec3) -> f32| {
                    Vec4::from_array([f(&q[0]), f(&q[1]), f(&q[2]), f(&q[3])])
                };
                let got = disc.lookup_x4(lane(|d| d.x), lane(|d| d.y), lane(|d| d.z));
                for (g, d) in got.iter().zip(q) {
                    let want = disc.lookup(*d);
                    assert_eq!(
                        g.to_array().map(f32::to_bits),
                        want.to_array().map(f32::to_bits),
                        "{d}"
                    );
                }
            }
        }
    }

    #[test]
    fn tables_invert_exactly() {
        let r = Radial::Table(mirror_ball::perspective_table(20.0, 512));
        for k in 0..=100 {
            let rho = k as f32 / 100.0;
            let back = r.rho(r.theta(rho)).unwrap();
            assert!((back - rho).abs() < 1e-5, "{rho} {back}");
        }
        assert!(r.rho(3.1).is_none());
    }
}
