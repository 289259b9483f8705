//! Importance sampling of a chart: directions drawn with density proportional to luminance ×
//! cell solid angle, with the exact solid-angle pdf of any direction.
//!
//! A cell is chosen from a two-level discrete distribution (rows, then the column within the
//! row) built in parallel, then a point uniformly inside the cell's valid part (the disc part
//! of rim cells, by rejection), which the chart maps to a direction. Hence
//! pdf(ω) = P(cell) / area(cell) / |dω/d(st)|, exact for the same cell in `sample` and `pdf`.
//!
//! Two discrete samplers are provided — CDF inversion ([`Distribution1D`], O(log n), keeps the
//! stratification of the input sample) and Walker alias tables ([`AliasTable`], O(1)); the
//! benchmark compares them. The MIS-compensated variant (Karlík et al. 2019, "MIS compensation:
//! optimizing sampling techniques in multiple importance sampling") samples
//! max(0, L − mean L) instead of L, leaving the flat part of the map to BSDF sampling.

use crate::chart::Chart;
use crate::latlong;
use glam::{Vec2, Vec3};
use ibl_core::alias::AliasTable;
use ibl_core::distribution::{Distribution1D, sample_discrete_lanes};
use ibl_core::hash::hash_words;
use ibl_core::{INV_4PI, ONE_MINUS_EPSILON, warp};
use rayon::prelude::*;

/// Which discrete sampler picks the cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SamplerKind {
    /// Two-level alias tables (O(1) per sample; 3× slower to build, no faster to sample on
    /// large maps, where memory latency dominates — see the benchmark).
    Alias,
    /// Two-level CDF inversion (O(log n) per sample; keeps the stratification of
    /// low-discrepancy input samples). The default.
    #[default]
    Cdf,
}

#[derive(Clone, Debug)]
enum Table {
    Cdf {
        marginal: Distribution1D,
        rows: Vec<Distribution1D>,
    },
    Alias {
        marginal: AliasTable,
        rows: Vec<AliasTable>,
    },
}

impl Table {
    #[inline]
    fn sample(&self, u: Vec2) -> (usize, usize, f32, Vec2) {
        match self {
            Table::Cdf { marginal, rows } => {
                let (r, pr, dv) = marginal.sample_discrete(u.y);
                let (c, pc, du) = rows[r].sample_discrete(u.x);
                (r, c, pr * pc, Vec2::new(du, dv))
            }
            Table::Alias { marginal, rows } => {
                let (r, pr, dv) = marginal.sample(u.y);
                let (c, pc, du) = rows[r].sample(u.x);
                (r, c, pr * pc, Vec2::new(du, dv))
            }
        }
    }

    // Always inlined: out of line it was 1.9 % of the sphere scene's profile (inlined: render
    // time 0.976 and 0.984, docs/speed.md).
    #[inline(always)]
    fn pmf(&self, r: usize, c: usize) -> f32 {
        match self {
            Table::Cdf { marginal, rows } => marginal.pmf(r) * rows[r].pmf(c),
            Table::Alias { marginal, rows } => marginal.pmf(r) * rows[r].pmf(c),
        }
    }
}

/// The importance sampler of one chart.
#[derive(Clone, Debug)]
pub struct Sampler {
    w: usize,
    h: usize,
    table: Table,
    /// st-area of each cell's valid part, for charts with partial (rim) cells.
    areas: Option<Vec<f32>>,
    full_area: f32,
    /// No cell has weight: sample the sphere uniformly.
    uniform: bool,
}

/// Per-cell luminance and solid angle of a chart, computed in parallel.
pub(crate) fn cell_terms(chart: &Chart) -> (Vec<f32>, Vec<f32>) {
    let (w, h, sheets) = chart.grid_dims();
    let mut lum = vec![0.0f32; w * h * sheets];
    let mut omega = vec![0.0f32; w * h * sheets];
    lum.par_chunks_mut(w)
        .zip(omega.par_chunks_mut(w))
        .enumerate()
        .for_each(|(row, (l, o))| chart.row_terms(row / h, row % h, false, l, o));
    (lum, omega)
}

/// Builds one discrete distribution per row of cells, in parallel, from the sampling weights
/// (luminance × solid angle, or max(0, luminance − mean) × solid angle) computed row by row,
/// so the full weight array never exists. Returns the rows and their weight sums.
fn build_rows<T: Send>(
    chart: &Chart,
    filtered: bool,
    mean: Option<f32>,
    make: impl Fn(&[f32]) -> T + Sync,
) -> (Vec<T>, Vec<f32>) {
    let (w, h, sheets) = chart.grid_dims();
    (0..h * sheets)
        .into_par_iter()
        .map_init(
            || (vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]),
            |(l, o, out), row| {
                chart.row_terms(row / h, row % h, filtered, l, o);
                let mut sum = 0.0f64;
                for i in 0..w {
                    let y = match mean {
                        Some(m) => (l[i] - m).max(0.0),
                        None => l[i],
                    };
                    let x = y * o[i];
                    out[i] = if x.is_finite() { x } else { 0.0 };
                    sum += out[i] as f64;
                }
                (make(out), sum as f32)
            },
        )
        .unzip()
}

/// The solid-angle-weighted mean luminance over the sphere.
fn mean_luminance(chart: &Chart, filtered: bool) -> f32 {
    let (w, h, sheets) = chart.grid_dims();
    let (num, den) = (0..h * sheets)
        .into_par_iter()
        .map_init(
            || (vec![0.0f32; w], vec![0.0f32; w]),
            |(l, o), row| {
                chart.row_terms(row / h, row % h, filtered, l, o);
                l.iter()
                    .zip(o.iter())
                    .fold((0.0f64, 0.0f64), |a, (&l, &o)| {
                        (a.0 + l as f64 * o as f64, a.1 + o as f64)
                    })
            },
        )
        .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    if den > 0.0 { (num / den) as f32 } else { 0.0 }
}

fn build_table(
    chart: &Chart,
    kind: SamplerKind,
    filtered: bool,
    mean: Option<f32>,
) -> (Table, bool) {
    match kind {
        SamplerKind::Cdf => {
            let (rows, sums) = build_rows(chart, filtered, mean, Distribution1D::new);
            let any = sums.iter().any(|&x| x > 0.0);
            (
                Table::Cdf {
                    marginal: Distribution1D::new(&sums),
                    rows,
                },
                any,
            )
        }
        SamplerKind::Alias => {
            let (rows, sums) = build_rows(chart, filtered, mean, AliasTable::new);
            let any = sums.iter().any(|&x| x > 0.0);
            (
                Table::Alias {
                    marginal: AliasTable::new(&sums),
                    rows,
                },
                any,
            )
        }
    }
}

impl Sampler {
    /// Builds the sampler of `chart`; with `filtered`, cell weights are the mean of the
    /// bilinearly filtered map over each cell, so that the pdf is positive wherever a filtered
    /// lookup is (what an estimator that samples the map alone needs to be unbiased).
    pub fn with_weights(
        chart: &Chart,
        kind: SamplerKind,
        compensated: bool,
        filtered: bool,
    ) -> Sampler {
        let (w, h, sheets) = chart.grid_dims();
        let (mut table, mut any) = build_table(
            chart,
            kind,
            filtered,
            compensated.then(|| mean_luminance(chart, filtered)),
        );
        // A constant map compensates to nothing: keep the plain weights then.
        if compensated && !any {
            (table, any) = build_table(chart, kind, filtered, None);
        }
        let uniform = !any;
        let areas = chart.has_partial_cells().then(|| {
            let mut a = vec![0.0f32; w * h * sheets];
            a.par_chunks_mut(w).enumerate().for_each(|(row, r)| {
                for (i, x) in r.iter_mut().enumerate() {
                    *x = chart.cell_area(i, row % h);
                }
            });
            a
        });
        Sampler {
            w,
            h,
            table,
            areas,
            full_area: 1.0 / (w * h) as f32,
            uniform,
        }
    }

    #[inline]
    fn area(&self, row: usize, col: usize) -> f32 {
        match &self.areas {
            Some(a) => a[row * self.w + col],
            None => self.full_area,
        }
    }

    /// Draws a map direction, its solid-angle pdf and the filtered radiance there (`None`
    /// only if the chart cannot map the chosen point, which a valid cell never produces).
    #[inline]
    pub fn sample(&self, chart: &Chart, u: Vec2) -> Option<(Vec3, f32, Vec3)> {
        if self.uniform {
            let d = warp::square_to_uniform_sphere(u);
            return Some((d, INV_4PI, chart.lookup(d)));
        }
        let (row, col, pmf, mut du) = self.table.sample(u);
        // Only cube maps have more than one sheet: spare the others an integer division on
        // the path from the drawn cell to its texels.
        let (sheet, j) = if row < self.h {
            (0, row)
        } else {
            (row / self.h, row % self.h)
        };
        let area = self.area(row, col);
        if area <= 0.0 || pmf <= 0.0 {
            return None;
        }
        let cell = |du: Vec2| {
            Vec2::new(
                ((col as f32 + du.x) / self.w as f32).min(ONE_MINUS_EPSILON),
                ((j as f32 + du.y) / self.h as f32).min(ONE_MINUS_EPSILON),
            )
        };
        let mut st = cell(du);
        if self.areas.is_some() && area < self.full_area && !chart.st_valid(st) {
            // A rim cell: uniform on its part inside the disc, by rejection with fresh
            // numbers derived from the sample.
            let seed = [u.x.to_bits(), u.y.to_bits()];
            let mut found = false;
            for k in 0..256u32 {
                let a = hash_words(&[seed[0], seed[1], 2 * k]);
                let b = hash_words(&[seed[0], seed[1], 2 * k + 1]);
                du = Vec2::new(a as f32, b as f32) * (1.0 / 4_294_967_296.0);
                st = cell(du.min(Vec2::splat(ONE_MINUS_EPSILON)));
                if chart.st_valid(st) {
                    found = true;
                    break;
                }
            }
            if !found {
                return None;
            }
        }
        let (d, jac) = chart.st_to_dir_jacobian(sheet, st)?;
        if jac <= 0.0 {
            return None;
        }
        Some((d, pmf / (area * jac), chart.lookup_st(sheet, st)))
    }

    /// [`Self::sample`] of `N` lanes, bit for bit lane by lane ([`crate::lanes`]). A lat-long
    /// map's CDF sampler (the renderer's) steps the lanes together stage by stage: both table
    /// searches, cell → direction, then the texels; other charts and samplers draw lane by
    /// lane.
    #[inline(always)]
    // Lane loops index several lane arrays in step: clearer as indices than as zips.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn sample_lanes<const N: usize>(
        &self,
        chart: &Chart,
        u: [Vec2; N],
    ) -> [Option<(Vec3, f32, Vec3)>; N] {
        let (Chart::LatLong(map), Table::Cdf { marginal, rows }, None, false) =
            (chart, &self.table, &self.areas, self.uniform)
        else {
            return crate::lanes::each(&u, |u| self.sample(chart, u));
        };
        let (row, pr, dv) = sample_discrete_lanes([marginal; N], crate::lanes::each(&u, |u| u.y));
        let (col, pc, du) = sample_discrete_lanes(
            std::array::from_fn(|l| &rows[row[l]]),
            crate::lanes::each(&u, |u| u.x),
        );
        // What `sample` computes for a chart of one sheet of whole cells (rows < h), in plain
        // loops over lane arrays, which the compiler turns into vector operations (indices
        // as i32: exact, and the conversion the vector units have).
        let (w, h) = (self.w as f32, self.h as f32);
        let (mut s, mut t) = ([0.0f32; N], [0.0f32; N]);
        for l in 0..N {
            s[l] = ((col[l] as i32 as f32 + du[l]) / w).min(ONE_MINUS_EPSILON);
            t[l] = ((row[l] as i32 as f32 + dv[l]) / h).min(ONE_MINUS_EPSILON);
        }
        let (mut dx, mut dy, mut dz, mut jac) =
            ([0.0f32; N], [0.0f32; N], [0.0f32; N], [0.0f32; N]);
        for l in 0..N {
            let (d, j) = latlong::uv_to_dir_jacobian(Vec2::new(s[l], t[l]));
            (dx[l], dy[l], dz[l], jac[l]) = (d.x, d.y, d.z, j);
        }
        let mut radiance = [Vec3::ZERO; N];
        for l in 0..N {
            radiance[l] = map.lookup_uv(Vec2::new(s[l], t[l]));
        }
        let area = self.full_area;
        std::array::from_fn(|l| {
            let pmf = pr[l] * pc[l];
            if area <= 0.0 || pmf <= 0.0 || jac[l] <= 0.0 {
                return None;
            }
            let d = Vec3::new(dx[l], dy[l], dz[l]);
            Some((d, pmf / (area * jac[l]), radiance[l]))
        })
    }

    /// The solid-angle density of [`Self::sample`] at map direction `d` (unit).
    #[inline]
    pub fn pdf(&self, chart: &Chart, d: Vec3) -> f32 {
        if self.uniform {
            return INV_4PI;
        }
        let Some((sheet, st, jac)) = chart.dir_to_st_jacobian(d) else {
            return 0.0;
        };
        self.pdf_st(chart, sheet, st, jac)
    }

    /// The cell (column, row of its sheet) holding cell coordinates `st`.
    #[inline]
    fn cell(&self, st: Vec2) -> (usize, usize) {
        let col = ((st.x * self.w as f32) as usize).min(self.w - 1);
        let j = ((st.y * self.h as f32).max(0.0) as usize).min(self.h - 1);
        (col, j)
    }

    /// Asks the CPU to bring what [`Self::pdf_st`] of `st` on sheet 0 reads into cache (a
    /// hint: it changes no value).
    #[inline]
    pub fn prefetch_pdf(&self, st: Vec2) {
        if self.uniform {
            return;
        }
        let (col, j) = self.cell(st);
        match &self.table {
            Table::Cdf { rows, .. } => rows[j].prefetch_pmf(col),
            Table::Alias { .. } => {}
        }
    }

    /// [`Self::pdf`] of the direction at cell coordinates `st` of `sheet` with Jacobian
    /// `jac`, as [`Chart::dir_to_st_jacobian`] gives them.
    #[inline(always)]
    pub fn pdf_st(&self, chart: &Chart, sheet: usize, st: Vec2, jac: f32) -> f32 {
        if self.uniform {
            return INV_4PI;
        }
        let (col, j) = self.cell(st);
        let row = sheet * self.h + j;
        let area = self.area(row, col);
        if area <= 0.0 || jac <= 0.0 || !chart.st_valid(st) {
            return 0.0;
        }
        self.table.pmf(row, col) / (area * jac)
    }
}
