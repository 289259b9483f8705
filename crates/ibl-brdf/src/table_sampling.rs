//! Importance sampling of tabulated BRDFs.
//!
//! Both layouts sample a mixture `pdf = c·cos θi/π + (1 − c)·p_table` with the cosine
//! fraction `c` ([`COSINE_FRACTION`] by default, `Tabulated::with_cosine_fraction`). The cosine part makes the pdf positive wherever fr can
//! be (a piecewise-constant table density is zero in cells whose node values are zero even
//! though interpolation reaches into them) and bounds the weight fr·cos/pdf by π·fr/c.
//!
//! **In/out layout.** For each outgoing node (θo, φo) a [`Distribution2D`] over the table's
//! own (θi, φi) bins with cell weights luminance(fr at the node)·∫cell cos θi dω (the cosine
//! integral is exact: Δφ·(sin²θ₁ − sin²θ₀)/2). Within a cell, directions are uniform in solid
//! angle (cos θ uniform between the edges), so the table density is `pmf(cell)/Ω(cell)`.
//! Isotropic tables keep one distribution per θo over (θi, φi − φo).
//!
//! **Half/difference layout.** A per-ωo table over (θi, φi) would have to be very fine to
//! resolve a MERL specular peak, so instead each of [`HALF_DIFF_THETA_O_NODES`] outgoing
//! nodes (θo at bin centres, φo = 0) holds a distribution over the *half vector* h, binned in
//! the table's own square-root-warped θh bins × [`HALF_DIFF_PHI_H_BINS`] φh bins. The peak of
//! every glossy lobe sits at θh ≈ 0 for every ωo, exactly where the warped bins are finest.
//! Cell weights are luminance(fr)·cos θi·4(ωo·h)·Ω(cell) at the cell centre, ωi = reflect(ωo,
//! h); the Jacobian dωh/dωi = 1/(4 ωo·h) turns the half-vector density into
//! `p(ωi) = p_h(h)/(4 ωi·h)`. Half vectors that reflect below the surface (or face away from
//! ωo) are rejected, and the density above stays exact. The tables are rebuilt on load (about
//! 184 000 table lookups for a MERL-sized table: milliseconds), not stored.
//!
//! **Between outgoing nodes** the sampler is *interpolated*, not nearest: it picks one of the
//! two (in/out anisotropic: four) neighbouring nodes with probability equal to its linear
//! interpolation weight, and the pdf is the same weighted sum of the nodes' densities — still
//! exact, and continuous in ωo.

use ibl_core::distribution::Distribution2D;
use ibl_core::{INV_PI, ONE_MINUS_EPSILON, Rgb, Vec2, Vec3, luminance, warp};
use std::f32::consts::{FRAC_PI_2, TAU};

use crate::Lookup;
use crate::half_diff::{HalfDiff, HalfDiffTable, theta_h_bins, theta_h_centre, theta_h_edge};
use crate::interpolation::AxisPos;
use crate::tabulated::{InOutTable, Table, angles, direction};

/// Fraction of samples drawn from the cosine hemisphere (defensive mixture), chosen by the
/// variance benchmark (`cargo xtask bench brdf`, "cosine fraction" table): under a smooth sky a
/// smaller fraction is better (c = 0.02 gives 0.70× the variance of 0.1 on a sharp lobe), under
/// a sky with a small sun off the lobe a larger one is (c = 0.4: 0.51×). c = 0.1 stays within
/// 2× of the best fraction in every case measured, the smallest worst case of those tried;
/// with MIS the environment sampler takes care of the sun anyway.
pub const COSINE_FRACTION: f32 = 0.1;
/// Outgoing θ nodes of the half/difference sampler.
pub const HALF_DIFF_THETA_O_NODES: usize = 32;
/// φh bins of the half/difference sampler.
pub const HALF_DIFF_PHI_H_BINS: usize = 64;

/// The sampler of a table of either layout.
#[derive(Clone, Debug)]
pub(crate) enum TableSampler {
    InOut(InOutSampler),
    HalfDiff(HalfDiffSampler),
}

/// Picks one of up to four nodes by weight, remapping `u` for reuse.
#[inline]
fn pick(nodes: &[(usize, f32)], u: f32) -> (usize, f32) {
    let mut acc = 0.0;
    for (k, &(i, w)) in nodes.iter().enumerate() {
        if w <= 0.0 {
            continue;
        }
        if u < acc + w || k == nodes.len() - 1 {
            return (i, ((u - acc) / w).clamp(0.0, ONE_MINUS_EPSILON));
        }
        acc += w;
    }
    // Only reached if every weight is 0, which the callers never produce.
    (nodes[0].0, u)
}

/// 1 − cos θ at polar bin edges, as 2 sin²(θ/2) so that the tiny bins next to the pole
/// (MERL's first θh bin is 2·10⁻⁴ rad wide) keep their size in f32.
fn one_minus_cos(theta: f64) -> f32 {
    (2.0 * (0.5 * theta).sin().powi(2)) as f32
}

/// Draws cos θ and sin θ uniformly in solid angle between two edges given as 1 − cos θ.
#[inline]
fn polar_in_cell(x0: f32, x1: f32, r: f32) -> (f32, f32) {
    let x = x0 + r * (x1 - x0);
    (1.0 - x, (x * (2.0 - x)).max(0.0).sqrt())
}

impl TableSampler {
    pub fn build(table: &Table) -> Self {
        match table {
            Table::InOut(t) => TableSampler::InOut(InOutSampler::build(t)),
            Table::HalfDiff(t) => TableSampler::HalfDiff(HalfDiffSampler::build(t)),
        }
    }

    pub fn bytes(&self) -> usize {
        // Each Distribution1D holds func + cdf: about 8 bytes per cell plus the marginals.
        let cells = match self {
            TableSampler::InOut(s) => s.dists.len() * s.nti * s.npi,
            TableSampler::HalfDiff(s) => s.dists.len() * s.nth * s.nph,
        };
        cells * 8
    }

    /// Draws ωi for ωo (above the surface), cosine-sampling a fraction `c` of the draws; may
    /// return a direction below the surface.
    #[inline]
    pub fn sample(&self, wo: Vec3, u: Vec2, c: f32) -> Option<Vec3> {
        if u.x < c {
            let ux = (u.x / c).min(ONE_MINUS_EPSILON);
            return Some(warp::square_to_cosine_hemisphere(Vec2::new(ux, u.y)));
        }
        let u = Vec2::new(((u.x - c) / (1.0 - c)).min(ONE_MINUS_EPSILON), u.y);
        match self {
            TableSampler::InOut(s) => s.sample(wo, u),
            TableSampler::HalfDiff(s) => s.sample(wo, u),
        }
    }

    /// The mixture density with cosine fraction `c` (callers have checked that both
    /// directions are above the surface).
    #[inline]
    pub fn pdf(&self, wi: Vec3, wo: Vec3, c: f32) -> f32 {
        let table = match self {
            TableSampler::InOut(s) => s.pdf(wi, wo),
            TableSampler::HalfDiff(s) => s.pdf(wi, wo),
        };
        c * wi.z.max(0.0) * INV_PI + (1.0 - c) * table
    }
}

/// Per-outgoing-node distributions over the in/out table's (θi, φi) bins.
#[derive(Clone, Debug)]
pub(crate) struct InOutSampler {
    nti: usize,
    npi: usize,
    nto: usize,
    npo: usize,
    /// Indexed `θo · nφo + φo`.
    dists: Vec<Distribution2D>,
    /// 1 − cos θ at the nθi + 1 edges.
    edges: Vec<f32>,
    /// Solid angle of a cell in θi row k.
    omega: Vec<f32>,
}

impl InOutSampler {
    fn build(t: &InOutTable) -> Self {
        let [nti, npi, nto, npo] = t.res();
        let edges: Vec<f32> = (0..=nti)
            .map(|k| one_minus_cos(k as f64 / nti as f64 * std::f64::consts::FRAC_PI_2))
            .collect();
        let dphi = TAU / npi as f32;
        let omega: Vec<f32> = (0..nti).map(|k| (edges[k + 1] - edges[k]) * dphi).collect();
        // ∫cell cos θ dω = Δφ (cos²θ₀ − cos²θ₁)/2.
        let cos_int: Vec<f32> = (0..nti)
            .map(|k| 0.5 * dphi * ((1.0 - edges[k]).powi(2) - (1.0 - edges[k + 1]).powi(2)))
            .collect();
        let mut dists = Vec::with_capacity(nto * npo);
        let mut func = vec![0.0f32; nti * npi];
        for to in 0..nto {
            for po in 0..npo {
                for ti in 0..nti {
                    for pi in 0..npi {
                        func[ti * npi + pi] =
                            luminance(t.at(ti, pi, to, po)).max(0.0) * cos_int[ti];
                    }
                }
                dists.push(Distribution2D::new(&func, npi, nti));
            }
        }
        InOutSampler {
            nti,
            npi,
            nto,
            npo,
            dists,
            edges,
            omega,
        }
    }

    /// The neighbouring outgoing nodes of ωo with their interpolation weights, and φo.
    #[inline]
    fn out_nodes(&self, wo: Vec3) -> ([(usize, f32); 4], f32) {
        let (to, po) = angles(wo);
        let a = AxisPos::clamped(to / FRAC_PI_2 * self.nto as f32, self.nto);
        if self.npo == 1 {
            return ([(a.i0, 1.0 - a.t), (a.i1, a.t), (0, 0.0), (0, 0.0)], po);
        }
        let b = AxisPos::wrapped(po / TAU * self.npo as f32, self.npo);
        let n = self.npo;
        (
            [
                (a.i0 * n + b.i0, (1.0 - a.t) * (1.0 - b.t)),
                (a.i0 * n + b.i1, (1.0 - a.t) * b.t),
                (a.i1 * n + b.i0, a.t * (1.0 - b.t)),
                (a.i1 * n + b.i1, a.t * b.t),
            ],
            po,
        )
    }

    #[inline]
    fn sample(&self, wo: Vec3, u: Vec2) -> Option<Vec3> {
        let (nodes, po) = self.out_nodes(wo);
        let (node, ux) = pick(&nodes, u.x);
        let (col, row, _, r) = self.dists[node].sample_cell(Vec2::new(ux, u.y));
        let (cos, sin) = polar_in_cell(self.edges[row], self.edges[row + 1], r.y);
        let mut phi = (col as f32 + r.x) / self.npi as f32 * TAU;
        if self.npo == 1 {
            phi += po;
        }
        let (sp, cp) = phi.sin_cos();
        Some(Vec3::new(sin * cp, sin * sp, cos))
    }

    #[inline]
    fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        let (nodes, po) = self.out_nodes(wo);
        let (ti, mut pi) = angles(wi);
        if self.npo == 1 {
            pi -= po;
        }
        let row = AxisPos::nearest_clamped(ti / FRAC_PI_2 * self.nti as f32, self.nti);
        let col = AxisPos::nearest_wrapped(pi / TAU * self.npi as f32, self.npi);
        let mut p = 0.0;
        for (node, w) in nodes {
            if w > 0.0 {
                p += w * self.dists[node].cell_pmf(col, row);
            }
        }
        p / self.omega[row]
    }
}

/// Per-θo distributions over half vectors for half/difference tables.
#[derive(Clone, Debug)]
pub(crate) struct HalfDiffSampler {
    nth: usize,
    nph: usize,
    /// One per θo node.
    dists: Vec<Distribution2D>,
    /// 1 − cos θh at the warped bin edges.
    edges: Vec<f32>,
    omega: Vec<f32>,
}

impl HalfDiffSampler {
    fn build(t: &HalfDiffTable) -> Self {
        let nth = t.res()[0];
        let nph = HALF_DIFF_PHI_H_BINS;
        let edges: Vec<f32> = (0..=nth)
            .map(|k| one_minus_cos(theta_h_edge(k, nth) as f64))
            .collect();
        let dphi = TAU / nph as f32;
        let omega: Vec<f32> = (0..nth).map(|k| (edges[k + 1] - edges[k]) * dphi).collect();
        let phis: Vec<(f32, f32)> = (0..nph)
            .map(|c| ((c as f32 + 0.5) * dphi).sin_cos())
            .collect();
        // One distribution per θo node; the nodes are independent, so they are built on all
        // cores (this is most of a pack's load time).
        let node = |j: usize| {
            let mut func = vec![0.0f32; nth * nph];
            let wo = direction(InOutTable::theta_node(j, HALF_DIFF_THETA_O_NODES), 0.0);
            for row in 0..nth {
                let theta_h = theta_h_centre(row, nth);
                let (sh, ch) = theta_h.sin_cos();
                for (col, &(sp, cp)) in phis.iter().enumerate() {
                    let h = Vec3::new(sh * cp, sh * sp, ch);
                    let c = wo.dot(h);
                    let wi_z = 2.0 * c * h.z - wo.z;
                    if c <= 0.0 || wi_z <= 0.0 {
                        continue;
                    }
                    // ωi = 2(ωo·h)h − ωo, so in h's frame d = (−ωo·x', −ωo·y', ωo·h): the
                    // half/difference angles follow without converting ωi.
                    let xp = Vec3::new(ch * cp, ch * sp, -sh);
                    let yp = Vec3::new(-sp, cp, 0.0);
                    let (dx, dy) = (-wo.dot(xp), -wo.dot(yp));
                    let coords = HalfDiff {
                        theta_h,
                        phi_h: 0.0,
                        theta_d: (dx * dx + dy * dy).sqrt().atan2(c),
                        phi_d: dy.atan2(dx),
                    };
                    let f: Rgb = t.eval_coords(coords, Lookup::Interpolated);
                    func[row * nph + col] = luminance(f).max(0.0) * wi_z * 4.0 * c * omega[row];
                }
            }
            Distribution2D::new(&func, nph, nth)
        };
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(HALF_DIFF_THETA_O_NODES);
        let mut slots: Vec<Option<Distribution2D>> = vec![None; HALF_DIFF_THETA_O_NODES];
        std::thread::scope(|scope| {
            for (k, chunk) in slots
                .chunks_mut(HALF_DIFF_THETA_O_NODES.div_ceil(threads))
                .enumerate()
            {
                let node = &node;
                let first = k * HALF_DIFF_THETA_O_NODES.div_ceil(threads);
                scope.spawn(move || {
                    for (i, slot) in chunk.iter_mut().enumerate() {
                        *slot = Some(node(first + i));
                    }
                });
            }
        });
        let dists: Vec<Distribution2D> = slots.into_iter().map(|d| d.expect("built")).collect();
        HalfDiffSampler {
            nth,
            nph,
            dists,
            edges,
            omega,
        }
    }

    #[inline]
    fn out_nodes(wo: Vec3) -> [(usize, f32); 2] {
        let (to, _) = angles(wo);
        let n = HALF_DIFF_THETA_O_NODES;
        let a = AxisPos::clamped(to / FRAC_PI_2 * n as f32, n);
        [(a.i0, 1.0 - a.t), (a.i1, a.t)]
    }

    #[inline]
    fn sample(&self, wo: Vec3, u: Vec2) -> Option<Vec3> {
        let (node, ux) = pick(&Self::out_nodes(wo), u.x);
        let (col, row, _, r) = self.dists[node].sample_cell(Vec2::new(ux, u.y));
        let (cos, sin) = polar_in_cell(self.edges[row], self.edges[row + 1], r.y);
        let phi = (col as f32 + r.x) / self.nph as f32 * TAU + wo.y.atan2(wo.x);
        let (sp, cp) = phi.sin_cos();
        let h = Vec3::new(sin * cp, sin * sp, cos);
        let c = wo.dot(h);
        if c <= 0.0 {
            return None;
        }
        Some((h * (2.0 * c) - wo).normalize())
    }

    #[inline]
    fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        let h = (wi + wo).normalize_or_zero();
        let c = wi.dot(h);
        if c <= 0.0 {
            return 0.0;
        }
        let (th, ph) = angles(h);
        let (_, po) = angles(wo);
        let row = AxisPos::nearest_clamped(theta_h_bins(th, self.nth), self.nth);
        let col = AxisPos::nearest_wrapped((ph - po) / TAU * self.nph as f32, self.nph);
        let mut p = 0.0;
        for (node, w) in Self::out_nodes(wo) {
            if w > 0.0 {
                p += w * self.dists[node].cell_pmf(col, row);
            }
        }
        p / (self.omega[row] * 4.0 * c)
    }
}
