//! Our lat-long map resampled to Mitsuba 3's texel placement, so that Mitsuba's `envmap`
//! emitter sends exactly the light ours does.
//!
//! Both use OpenEXR's directions (docs/envmap.md: u = 0.5 − atan2(x, z)/2π, which is
//! Mitsuba's atan2(x, −z)/2π; v = acos(y)/π) and bilinear lookups, but the texels sit
//! differently. Mitsuba 3.9's `envmap` (checked against its emitter at run time by the driver,
//! and in its source): column i of a W-wide map at u = (i + ½)/W, as ours, wrapping; row k of
//! an H'-tall map at v = k/(H' − 1), the first and last rows *on* the poles, clamped. Ours puts
//! row j at v = (j + ½)/H and continues across a pole into the same row half a turn round.
//!
//! With H' = 2H + 1 every one of our rows is a Mitsuba row (k = 2j + 1), and Mitsuba's rows in
//! between (k = 2j, and the poles k = 0, 2H) sit where our lookup is linear in v between two of
//! its knots. So sampling our bilinear lookup at Mitsuba's texel centres gives a map whose
//! Mitsuba lookup is our lookup again, everywhere — an identity up to float rounding, tested
//! below — and not a blur of it.

use glam::Vec2;
use ibl_envmap::grid::Grid;
use ibl_envmap::latlong::LatLong;

/// The lat-long coordinates (u, v) of texel (i, k) of a `w × h` map in Mitsuba's placement.
pub fn mitsuba_texel_uv(i: usize, k: usize, w: usize, h: usize) -> Vec2 {
    Vec2::new(
        (i as f32 + 0.5) / w as f32,
        k as f32 / (h.max(2) - 1) as f32,
    )
}

/// `map` resampled to Mitsuba's placement: W × (2H + 1) texels whose Mitsuba lookup equals
/// our lookup of `map` in every direction.
pub fn to_mitsuba(map: &LatLong) -> Grid {
    let (w, h) = (map.grid.w, 2 * map.grid.h + 1);
    let mut out = Grid::new(w, h);
    for k in 0..h {
        for i in 0..w {
            let c = map.lookup_uv(mitsuba_texel_uv(i, k, w, h));
            out.data[k * w + i] = c.extend(1.0);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec4;
    use ibl_core::hash::hash_u32;
    use ibl_envmap::grid::Placement;

    /// Mitsuba 3.9's `envmap` lookup at (u, v) on a map in its placement (its `eval_spectrum`:
    /// a padding column repeats column 0, u shifted by half a texel and wrapped, v scaled by
    /// H − 1, the cell index clamped to the last full cell). Written out here so that these tests
    /// can check the resampling without Mitsuba; the benchmark's driver checks the real one.
    fn mitsuba_lookup(g: &Grid, uv: Vec2) -> Vec4 {
        let (w, h) = (g.w, g.h);
        let mut u = f64::from(uv.x) - 0.5 / w as f64;
        u -= u.floor();
        let mut v = f64::from(uv.y);
        v -= v.floor();
        // The padded map is (w + 1) × h: scale by (res − 1) = (w, h − 1).
        let (x, y) = (u * w as f64, v * (h - 1) as f64);
        let (i, k) = ((x as usize).min(w - 1), (y as usize).min(h - 2));
        let (fx, fy) = (x - i as f64, y - k as f64);
        let at = |i: usize, k: usize| g.data[k * w + i % w].as_dvec4();
        let top = at(i, k) * (1.0 - fx) + at(i + 1, k) * fx;
        let bottom = at(i, k + 1) * (1.0 - fx) + at(i + 1, k + 1) * fx;
        (top * (1.0 - fy) + bottom * fy).as_vec4()
    }

    /// A map of hashed texels, every 17th or so `bright` times brighter (a sun's contrast).
    fn map(w: usize, h: usize, bright: f32) -> LatLong {
        let mut grid = Grid::new(w, h);
        for (n, t) in grid.data.iter_mut().enumerate() {
            let x = hash_u32(n as u32) as f32 / u32::MAX as f32;
            let k = if hash_u32(n as u32 ^ 0x5bd1_e995).is_multiple_of(17) {
                bright
            } else {
                1.0
            };
            *t = Vec4::new(x, 1.0 - x, x * x, 0.0) * k;
        }
        LatLong {
            grid,
            placement: Placement::Centred,
        }
    }

    fn unit(n: u32, salt: u32) -> f32 {
        (hash_u32(n.wrapping_mul(0x9E37_79B9) ^ hash_u32(salt)) >> 8) as f32 / (1u32 << 24) as f32
    }

    #[test]
    fn our_rows_are_mitsuba_rows_and_the_rows_between_are_their_means() {
        let m = map(16, 8, 1.0e3);
        let g = to_mitsuba(&m);
        assert_eq!((g.w, g.h), (16, 17));
        for j in 0..8 {
            for i in 0..16 {
                let ours = m.grid.at(i, j);
                let theirs = g.at(i, 2 * j + 1);
                assert!(
                    (ours - theirs).abs().max_element() <= 1e-6 * ours.abs().max_element(),
                    "texel ({i}, {j}): {ours} vs {theirs}"
                );
                if j > 0 {
                    let mid = 0.5 * (m.grid.at(i, j - 1) + ours);
                    let theirs = g.at(i, 2 * j);
                    assert!(
                        (mid - theirs).abs().max_element() <= 1e-6 * mid.abs().max_element(),
                        "between rows {} and {j}, column {i}: {mid} vs {theirs}",
                        j - 1
                    );
                }
            }
        }
        // The poles: the mean of the end row and the same row half a turn round.
        for i in 0..16 {
            let pole = 0.5 * (m.grid.at(i, 0) + m.grid.at((i + 8) % 16, 0));
            let theirs = g.at(i, 0);
            assert!(
                (pole - theirs).abs().max_element() <= 1e-6 * pole.abs().max_element(),
                "north pole, column {i}: {pole} vs {theirs}"
            );
        }
    }

    #[test]
    fn mitsuba_lookup_of_the_resampled_map_is_our_lookup() {
        // Without and with bright texels, on even and odd widths.
        for (w, h, bright) in [(16usize, 8usize, 1.0f32), (64, 32, 1.0e3), (10, 5, 1.0e3)] {
            let m = map(w, h, bright);
            let g = to_mitsuba(&m);
            let mut worst = 0.0f32;
            // Uniform points, and points crowded onto the seam and the poles.
            for n in 0..20_000u32 {
                let (mut u, mut v) = (unit(n, 1), unit(n, 2));
                match n % 4 {
                    1 => u = (u - 0.5) * 2.0 / w as f32 + if u < 0.5 { 1.0 } else { 0.0 },
                    2 => v *= 1.0 / h as f32,
                    3 => v = 1.0 - v / h as f32,
                    _ => {}
                }
                let u = u.rem_euclid(1.0).min(ibl_core::ONE_MINUS_EPSILON);
                let uv = Vec2::new(u, v);
                let ours = m.lookup_uv(uv);
                let theirs = mitsuba_lookup(&g, uv).truncate();
                // Relative to the brightest texel (bilinear weights are rounded differently in
                // the two formulas); with `bright` = 1 that is relative to every texel, while a
                // texel off by half a step would be off by ~0.1 of the contrast.
                let err = (ours - theirs).abs().max_element() / bright;
                worst = worst.max(err);
            }
            assert!(
                worst < 2e-6,
                "{w}×{h}: worst error {worst} of the brightest texel"
            );
        }
    }
}
