//! Tabulated (measured) BRDFs: the in/out table `fr[θi][φi][θo][φo][colour]`, and
//! [`Tabulated`], a table of either layout together with its importance sampler.
//!
//! In/out layout: θ ∈ [0, π/2] and φ ∈ [0, 2π), each axis split into equal bins with the table
//! node at each bin's centre, so a lookup exactly at a centre returns the stored value. Between
//! centres the lookup is multilinear over the four angles, φ wrapping around and θ holding the
//! end value beyond the first and last centre. An isotropic table is the same layout with one
//! φo bin: lookups rotate the pair so that φo = 0, i.e. its φi axis holds φi − φo.

use anyhow::{Result, bail};
use ibl_core::{Rgb, Vec2, Vec3};
use std::f32::consts::{FRAC_PI_2, TAU};

use crate::half_diff::HalfDiffTable;
use crate::interpolation::AxisPos;
use crate::table_sampling::TableSampler;
use crate::{BrdfSample, Lookup};

/// Polar angle and azimuth (in [0, 2π)) of a unit direction in the shading frame.
#[inline]
pub fn angles(w: Vec3) -> (f32, f32) {
    let theta = (w.x * w.x + w.y * w.y).sqrt().atan2(w.z);
    let phi = w.y.atan2(w.x);
    (theta, if phi < 0.0 { phi + TAU } else { phi })
}

/// The unit direction at polar angle θ and azimuth φ.
#[inline]
pub fn direction(theta: f32, phi: f32) -> Vec3 {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    Vec3::new(st * cp, st * sp, ct)
}

/// A BRDF tabulated over (θi, φi, θo, φo), nodes at bin centres.
#[derive(Clone)]
pub struct InOutTable {
    res: [usize; 4],
    values: Vec<Rgb>,
}

impl InOutTable {
    /// A table of `res = [nθi, nφi, nθo, nφo]` with
    /// `values[((θi·nφi + φi)·nθo + θo)·nφo + φo]`. `nφo = 1` makes it isotropic.
    /// Values must be finite and non-negative.
    pub fn new(res: [usize; 4], values: Vec<Rgb>) -> Result<Self> {
        if res.contains(&0) {
            bail!("in/out table resolution {res:?} has an empty axis");
        }
        let n = res.iter().product::<usize>();
        if values.len() != n {
            bail!(
                "in/out table {res:?} needs {n} entries, got {}",
                values.len()
            );
        }
        if let Some(i) = values
            .iter()
            .position(|v| !v.is_finite() || v.min_element() < 0.0)
        {
            bail!("in/out table entry {i} is {:?}", values[i]);
        }
        Ok(InOutTable { res, values })
    }

    /// Tabulates `f(ωi, ωo)` at the bin centres (φo = 0 for isotropic tables).
    pub fn from_fn(res: [usize; 4], f: impl Fn(Vec3, Vec3) -> Rgb) -> Result<Self> {
        let mut values = Vec::with_capacity(res.iter().product());
        for ti in 0..res[0] {
            for pi in 0..res[1] {
                let wi = direction(Self::theta_node(ti, res[0]), Self::phi_node(pi, res[1]));
                for to in 0..res[2] {
                    for po in 0..res[3] {
                        let wo =
                            direction(Self::theta_node(to, res[2]), Self::phi_o_node(po, res[3]));
                        values.push(f(wi, wo));
                    }
                }
            }
        }
        Self::new(res, values)
    }

    /// θ of node `k` of `n` (bin centre).
    #[inline]
    pub fn theta_node(k: usize, n: usize) -> f32 {
        (k as f32 + 0.5) / n as f32 * FRAC_PI_2
    }

    /// φ of node `k` of `n` (bin centre).
    #[inline]
    pub fn phi_node(k: usize, n: usize) -> f32 {
        (k as f32 + 0.5) / n as f32 * TAU
    }

    /// φo of node `k` of `n`: the bin centre, or 0 for an isotropic table (one φo bin).
    #[inline]
    pub fn phi_o_node(k: usize, n: usize) -> f32 {
        if n == 1 { 0.0 } else { Self::phi_node(k, n) }
    }

    /// Resolution `[nθi, nφi, nθo, nφo]`.
    pub fn res(&self) -> [usize; 4] {
        self.res
    }

    /// Whether the table has a single φo bin (isotropic).
    pub fn is_isotropic(&self) -> bool {
        self.res[3] == 1
    }

    /// The stored values in table order.
    pub fn values(&self) -> &[Rgb] {
        &self.values
    }

    /// The value at node (θi, φi, θo, φo).
    #[inline]
    pub fn at(&self, ti: usize, pi: usize, to: usize, po: usize) -> Rgb {
        let [_, npi, nto, npo] = self.res;
        self.values[((ti * npi + pi) * nto + to) * npo + po]
    }

    /// fr(ωi, ωo) by table lookup (no hemisphere test).
    #[inline]
    pub fn eval(&self, wi: Vec3, wo: Vec3, lookup: Lookup) -> Rgb {
        let [nti, npi, nto, npo] = self.res;
        let (ti, mut pi) = angles(wi);
        let (to, mut po) = angles(wo);
        if npo == 1 {
            pi -= po;
            po = 0.0;
        }
        let xti = ti / FRAC_PI_2 * nti as f32;
        let xpi = pi / TAU * npi as f32;
        let xto = to / FRAC_PI_2 * nto as f32;
        let xpo = po / TAU * npo as f32;
        match lookup {
            Lookup::Nearest => self.at(
                AxisPos::nearest_clamped(xti, nti),
                AxisPos::nearest_wrapped(xpi, npi),
                AxisPos::nearest_clamped(xto, nto),
                AxisPos::nearest_wrapped(xpo, npo),
            ),
            Lookup::Interpolated => {
                let a = AxisPos::polar(xti, nti);
                let c = AxisPos::polar(xto, nto);
                let half = |flip: bool| if flip { 0.5 } else { 0.0 };
                let mut acc = Rgb::ZERO;
                for (i, wa, fi) in a {
                    for (k, wc, fk) in c {
                        let w = wa * wc;
                        if w == 0.0 {
                            continue;
                        }
                        // Across the pole the azimuth turns by π (half a turn, in bins).
                        let (bx, dx) = if npo == 1 {
                            (xpi + (half(fi) - half(fk)) * npi as f32, 0.0)
                        } else {
                            (xpi + half(fi) * npi as f32, xpo + half(fk) * npo as f32)
                        };
                        let b = AxisPos::wrapped(bx, npi);
                        for (j, wb) in [(b.i0, 1.0 - b.t), (b.i1, b.t)] {
                            let wab = w * wb;
                            if npo == 1 {
                                acc += self.at(i, j, k, 0) * wab;
                            } else {
                                let d = AxisPos::wrapped(dx, npo);
                                acc += self.at(i, j, k, d.i0) * (wab * (1.0 - d.t))
                                    + self.at(i, j, k, d.i1) * (wab * d.t);
                            }
                        }
                    }
                }
                acc
            }
        }
    }
}

/// The storage layout of a tabulated BRDF.
#[derive(Clone, Debug)]
pub enum Table {
    /// `fr[θi][φi][θo][φo]`.
    InOut(InOutTable),
    /// `fr[θh][θd][φd]` (Rusinkiewicz; MERL).
    HalfDiff(HalfDiffTable),
}

impl Table {
    /// fr by lookup, without the hemisphere test.
    #[inline]
    pub fn eval(&self, wi: Vec3, wo: Vec3, lookup: Lookup) -> Rgb {
        match self {
            Table::InOut(t) => t.eval(wi, wo, lookup),
            Table::HalfDiff(t) => t.eval(wi, wo, lookup),
        }
    }

    /// Number of stored RGB entries.
    pub fn len(&self) -> usize {
        match self {
            Table::InOut(t) => t.values().len(),
            Table::HalfDiff(t) => t.values().len(),
        }
    }

    /// Always false: tables have at least one entry.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The stored values in table order.
    pub fn values(&self) -> &[Rgb] {
        match self {
            Table::InOut(t) => t.values(),
            Table::HalfDiff(t) => t.values(),
        }
    }
}

/// A measured BRDF: a table of either layout plus its importance sampler (built when the table
/// is made, in milliseconds), answering `eval`, `sample` and `pdf` like the analytic models.
#[derive(Clone)]
pub struct Tabulated {
    table: Table,
    sampler: TableSampler,
    lookup: Lookup,
    no_data: u64,
    cosine_fraction: f32,
    /// Estimated on first use (a few thousand lookups).
    equivalent_exponent: std::sync::OnceLock<Option<f32>>,
}

impl Tabulated {
    /// Wraps a table and builds its sampler. Lookups interpolate.
    pub fn new(table: Table) -> Self {
        let sampler = TableSampler::build(&table);
        Tabulated {
            table,
            sampler,
            lookup: Lookup::Interpolated,
            no_data: 0,
            cosine_fraction: crate::table_sampling::COSINE_FRACTION,
            equivalent_exponent: std::sync::OnceLock::new(),
        }
    }

    /// The Phong exponent n whose lobe has the same spread as this table's glossy lobe at
    /// normal incidence (for reflection occlusion and strategy choices), or `None` when the
    /// table has no lobe above its diffuse floor.
    ///
    /// With ωo = n, the diffuse floor (the smallest fr over the hemisphere) is removed and the
    /// mean of cos θi under the density ∝ (fr − floor)·cos θi is matched to the Phong value
    /// (n+2)/(n+3), i.e. n = (3E − 2)/(1 − E). A half-angle lobe cosᵐθh gives n ≈ m/4, as
    /// expected. Computed once, on first call.
    pub fn equivalent_phong_exponent(&self) -> Option<f32> {
        *self
            .equivalent_exponent
            .get_or_init(|| self.estimate_exponent())
    }

    fn estimate_exponent(&self) -> Option<f32> {
        // A geometric grid in s = 1 − cos θi resolves lobes of any width; a few azimuths
        // average out anisotropy.
        let (ns, np) = (1500usize, 8usize);
        let s_min = 1e-8f64;
        let ratio = (1.0 / s_min).powf(1.0 / ns as f64);
        let mut rings = Vec::with_capacity(ns + 1);
        for k in 0..=ns {
            let (s0, s1) = if k == 0 {
                (0.0, s_min)
            } else {
                (
                    s_min * ratio.powi(k as i32 - 1),
                    s_min * ratio.powi(k as i32),
                )
            };
            let s = 0.5 * (s0 + s1);
            let cos = 1.0 - s;
            let sin = (s * (2.0 - s)).max(0.0).sqrt();
            let mut y = 0.0f64;
            for j in 0..np {
                let phi = (j as f64 + 0.5) / np as f64 * std::f64::consts::TAU;
                let wi = Vec3::new(
                    (sin * phi.cos()) as f32,
                    (sin * phi.sin()) as f32,
                    cos as f32,
                );
                y += ibl_core::luminance(self.eval(wi, Vec3::Z)) as f64;
            }
            rings.push((cos, s1 - s0, y / np as f64));
        }
        let floor = rings.iter().map(|r| r.2).fold(f64::INFINITY, f64::min);
        let (mut w, mut wc) = (0.0f64, 0.0f64);
        for &(cos, ds, y) in &rings {
            let f = (y - floor).max(0.0) * cos * ds;
            w += f;
            wc += f * cos;
        }
        let peak = rings.iter().map(|r| r.2).fold(0.0, f64::max);
        if w <= 0.0 || peak <= floor * 1.01 {
            return None;
        }
        let e = (wc / w).min(1.0 - 1e-12);
        Some(((3.0 * e - 2.0) / (1.0 - e)).max(0.0) as f32)
    }

    /// The same BRDF with another fraction of cosine-hemisphere draws in its sampler
    /// (clamped to [0.001, 1]: it must stay positive so that the pdf is never zero where fr
    /// is not).
    pub fn with_cosine_fraction(mut self, c: f32) -> Self {
        self.cosine_fraction = if c.is_finite() {
            c.clamp(1e-3, 1.0)
        } else {
            crate::table_sampling::COSINE_FRACTION
        };
        self
    }

    /// The fraction of cosine-hemisphere draws in the sampler.
    pub fn cosine_fraction(&self) -> f32 {
        self.cosine_fraction
    }

    /// The same BRDF with another lookup mode (nearest bin reproduces the MERL reference
    /// reader exactly; interpolation is smoother).
    pub fn with_lookup(mut self, lookup: Lookup) -> Self {
        self.lookup = lookup;
        self
    }

    /// Records how many source entries had no data (they were filled from their neighbours).
    pub fn with_no_data(mut self, entries: u64) -> Self {
        self.no_data = entries;
        self
    }

    /// The table.
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// The lookup mode.
    pub fn lookup(&self) -> Lookup {
        self.lookup
    }

    /// How many entries of the source had no data.
    pub fn no_data_entries(&self) -> u64 {
        self.no_data
    }

    /// Bytes held by the sampling tables.
    pub fn sampler_bytes(&self) -> usize {
        self.sampler.bytes()
    }

    /// fr(ωi, ωo); 0 if either direction is below the surface.
    #[inline]
    pub fn eval(&self, wi: Vec3, wo: Vec3) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Rgb::ZERO;
        }
        self.table.eval(wi, wo, self.lookup).max(Rgb::ZERO)
    }

    /// Solid-angle density of [`Tabulated::sample`].
    #[inline]
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        self.sampler.pdf(wi, wo, self.cosine_fraction)
    }

    /// Draws ωi from the table sampler mixed with cosine sampling (see `table_sampling`).
    #[inline]
    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<BrdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = self.sampler.sample(wo, u, self.cosine_fraction)?;
        if wi.z <= 0.0 || !wi.is_finite() {
            return None;
        }
        let pdf = self.sampler.pdf(wi, wo, self.cosine_fraction);
        if pdf <= 0.0 || !pdf.is_finite() {
            return None;
        }
        let f = self.eval(wi, wo);
        Some(BrdfSample {
            wi,
            weight: f * (wi.z / pdf),
            pdf,
        })
    }
}

/// A summary, not the (possibly millions of) values.
impl std::fmt::Debug for InOutTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InOutTable")
            .field("res", &self.res)
            .finish_non_exhaustive()
    }
}

/// A summary: layout, resolution and settings, not the values or sampling tables.
impl std::fmt::Debug for Tabulated {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tabulated")
            .field("table", &self.table)
            .field("lookup", &self.lookup)
            .field("no_data", &self.no_data)
            .field("cosine_fraction", &self.cosine_fraction)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_out_lookups_at_nodes_and_wrap() {
        let res = [3, 4, 2, 5];
        let values: Vec<Rgb> = (0..120).map(|i| Rgb::splat(i as f32)).collect();
        let t = InOutTable::new(res, values).unwrap();
        for ti in 0..3 {
            for pi in 0..4 {
                for to in 0..2 {
                    for po in 0..5 {
                        let wi =
                            direction(InOutTable::theta_node(ti, 3), InOutTable::phi_node(pi, 4));
                        let wo =
                            direction(InOutTable::theta_node(to, 2), InOutTable::phi_node(po, 5));
                        for l in [Lookup::Nearest, Lookup::Interpolated] {
                            let got = t.eval(wi, wo, l).x;
                            assert!((got - t.at(ti, pi, to, po).x).abs() < 1e-3, "{got}");
                        }
                    }
                }
            }
        }
        // φi = 0 lies halfway between the last and the first φi node.
        let wi = direction(InOutTable::theta_node(1, 3), 0.0);
        let wo = direction(InOutTable::theta_node(0, 2), InOutTable::phi_node(2, 5));
        let got = t.eval(wi, wo, Lookup::Interpolated).x;
        let want = 0.5 * (t.at(1, 3, 0, 2).x + t.at(1, 0, 0, 2).x);
        assert!((got - want).abs() < 1e-3, "{got} vs {want}");
    }

    #[test]
    fn isotropic_tables_rotate_to_phi_o_zero() {
        let f = |wi: Vec3, wo: Vec3| {
            let (_, pi) = angles(wi);
            let (_, po) = angles(wo);
            Rgb::splat(1.0 + (pi - po).cos())
        };
        let t = InOutTable::from_fn([4, 16, 4, 1], f).unwrap();
        let wi = direction(
            InOutTable::theta_node(1, 4),
            1.0 + InOutTable::phi_node(3, 16),
        );
        let wo = direction(InOutTable::theta_node(2, 4), 1.0);
        let got = t.eval(wi, wo, Lookup::Interpolated).x;
        assert!((got - t.at(1, 3, 2, 0).x).abs() < 1e-4);
    }
}
