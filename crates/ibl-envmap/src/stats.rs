//! Summary statistics of a map, for `envmap-convert info`: luminance range and mean, the
//! brightest direction and the total power ∫ L dω.

use crate::chart::Chart;
use crate::envmap::EnvMap;
use crate::sampling::cell_terms;
use glam::{Vec2, Vec3};
use ibl_core::{PI, Rgb};

/// What `info` prints.
#[derive(Clone, Debug)]
pub struct Stats {
    /// Human-readable resolution (e.g. "1024×512", "6 faces of 256²").
    pub resolution: String,
    /// Smallest texel luminance.
    pub min_luminance: f32,
    /// Solid-angle-weighted mean luminance over the sphere (∫ Y dω / 4π).
    pub mean_luminance: f32,
    /// Largest texel luminance.
    pub max_luminance: f32,
    /// World direction of the brightest texel.
    pub brightest_dir: Vec3,
    /// ∫ L dω over the sphere (RGB), after the transform's scale.
    pub power: Rgb,
}

/// Computes the statistics of a map (constants give their value everywhere).
pub fn stats(env: &EnvMap) -> Stats {
    let Some(chart) = env.chart() else {
        let c = env.eval(Vec3::Z);
        let y = ibl_core::luminance(c);
        return Stats {
            resolution: "constant".into(),
            min_luminance: y,
            mean_luminance: y,
            max_luminance: y,
            brightest_dir: Vec3::Y,
            power: c * 4.0 * PI,
        };
    };
    let (w, h, _) = chart.grid_dims();
    let (_, omega) = cell_terms(chart);
    let mut min = f32::INFINITY;
    let mut max = -1.0f32;
    let mut arg = (0, 0, 0);
    let mut power = [0.0f64; 3];
    let mut total_omega = 0.0f64;
    for (k, &o) in omega.iter().enumerate() {
        if o <= 0.0 {
            continue;
        }
        let (sheet, j, i) = (k / (w * h), (k / w) % h, k % w);
        let c = chart.cell_rgb(sheet, i, j);
        let y = ibl_core::luminance(c);
        if y < min {
            min = y;
        }
        if y > max {
            max = y;
            arg = (sheet, i, j);
        }
        for ch in 0..3 {
            power[ch] += c[ch] as f64 * o as f64;
        }
        total_omega += o as f64;
    }
    let (sheet, i, j) = arg;
    let centre = Vec2::new((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
    let dir = chart.st_to_dir(sheet, centre).unwrap_or(Vec3::Z);
    let s = env.scale();
    let power = Rgb::new(power[0] as f32, power[1] as f32, power[2] as f32) * s;
    let resolution = match chart {
        Chart::LatLong(m) => format!("{}×{}", m.grid.w, m.grid.h),
        Chart::Cube(m) => format!("6 faces of {}×{}", m.n, m.n),
        Chart::Disc(m) => format!(
            "{}×{}, disc centre ({:.1}, {:.1}) radius {:.1} px",
            m.grid.w, m.grid.h, m.centre.x, m.centre.y, m.radius
        ),
    };
    let _ = total_omega;
    Stats {
        resolution,
        min_luminance: min * s,
        mean_luminance: ibl_core::luminance(power) / (4.0 * PI),
        max_luminance: max * s,
        brightest_dir: env.to_world(dir),
        power,
    }
}
