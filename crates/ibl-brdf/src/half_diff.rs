//! Rusinkiewicz's half/difference parametrization and the table that stores an isotropic BRDF
//! in it, as the MERL database does: fr[θh][θd][φd][colour].
//!
//! Why this layout: specular peaks are functions of θh alone, so they stay sharp at small
//! sizes, and the square-root warp of θh (bin k covers √(2θh/π) ∈ [k/n, (k+1)/n)) packs bins
//! near the peak. φd covers [0, π): reciprocity makes fr unchanged under φd → φd + π, so that
//! axis is periodic with period π (interpolation wraps). φh is dropped (isotropy).

use anyhow::{Result, bail};
use ibl_core::{Rgb, Vec3};
use std::f32::consts::{FRAC_PI_2, PI};

use crate::Lookup;
use crate::interpolation::AxisPos;

/// Half/difference angles of a pair of directions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfDiff {
    /// Polar angle of the half vector h = (ωi + ωo)/|ωi + ωo|.
    pub theta_h: f32,
    /// Azimuth of the half vector.
    pub phi_h: f32,
    /// Polar angle of ωi in the frame whose pole is h.
    pub theta_d: f32,
    /// Azimuth of ωi in that frame, in (−π, π].
    pub phi_d: f32,
}

/// The frame (x', y', h) of the difference vector for a half vector at (θh, φh): MERL's
/// rotation of ωi by −φh about z, then by −θh about y, written as dot products.
#[inline]
fn diff_frame(theta_h: f32, phi_h: f32) -> (Vec3, Vec3, Vec3) {
    let (sh, ch) = theta_h.sin_cos();
    let (sp, cp) = phi_h.sin_cos();
    let xp = Vec3::new(ch * cp, ch * sp, -sh);
    let yp = Vec3::new(-sp, cp, 0.0);
    let h = Vec3::new(sh * cp, sh * sp, ch);
    (xp, yp, h)
}

/// Converts (ωi, ωo) to half/difference angles. Angles come from `atan2`, never `acos`, so a
/// half vector within 10⁻⁵ rad of the normal (MERL's first θh bin) keeps its precision.
#[inline]
pub fn to_half_diff(wi: Vec3, wo: Vec3) -> HalfDiff {
    let h = (wi + wo).normalize_or(Vec3::Z);
    let theta_h = (h.x * h.x + h.y * h.y).sqrt().atan2(h.z);
    let phi_h = h.y.atan2(h.x);
    let (xp, yp, hz) = diff_frame(theta_h, phi_h);
    let d = Vec3::new(wi.dot(xp), wi.dot(yp), wi.dot(hz));
    HalfDiff {
        theta_h,
        phi_h,
        theta_d: (d.x * d.x + d.y * d.y).sqrt().atan2(d.z),
        phi_d: d.y.atan2(d.x),
    }
}

/// (θh, θd, φd) of a pair, without φh: the rotation by −φh is built from h's components
/// instead of from angles (two `atan2` and two `sin_cos` fewer than [`to_half_diff`]; this is
/// the lookup path).
#[inline]
pub fn half_diff_angles(wi: Vec3, wo: Vec3) -> (f32, f32, f32) {
    let h = (wi + wo).normalize_or(Vec3::Z);
    let rho = (h.x * h.x + h.y * h.y).sqrt();
    let theta_h = rho.atan2(h.z);
    let (cp, sp) = if rho > 0.0 {
        (h.x / rho, h.y / rho)
    } else {
        (1.0, 0.0)
    };
    let xp = Vec3::new(h.z * cp, h.z * sp, -rho);
    let yp = Vec3::new(-sp, cp, 0.0);
    let (dx, dy, dz) = (wi.dot(xp), wi.dot(yp), wi.dot(h));
    (theta_h, (dx * dx + dy * dy).sqrt().atan2(dz), dy.atan2(dx))
}

/// The inverse of [`to_half_diff`]: returns (ωi, ωo).
#[inline]
pub fn from_half_diff(c: HalfDiff) -> (Vec3, Vec3) {
    let (xp, yp, h) = diff_frame(c.theta_h, c.phi_h);
    let (sd, cd) = c.theta_d.sin_cos();
    let (sp, cp) = c.phi_d.sin_cos();
    let (dx, dy, dz) = (sd * cp, sd * sp, cd);
    let wi = xp * dx + yp * dy + h * dz;
    let wo = -xp * dx - yp * dy + h * dz;
    (wi.normalize(), wo.normalize())
}

/// θh of the centre of warped bin `k` of `n`: √(2θh/π) = (k + ½)/n.
#[inline]
pub fn theta_h_centre(k: usize, n: usize) -> f32 {
    let w = (k as f32 + 0.5) / n as f32;
    FRAC_PI_2 * w * w
}

/// θh at the lower edge of warped bin `k` of `n` (k = n gives π/2).
#[inline]
pub fn theta_h_edge(k: usize, n: usize) -> f32 {
    let w = k as f32 / n as f32;
    FRAC_PI_2 * w * w
}

/// Position of θh in warped bin units.
#[inline]
pub fn theta_h_bins(theta_h: f32, n: usize) -> f32 {
    (theta_h.max(0.0) / FRAC_PI_2).sqrt() * n as f32
}

/// φd folded into [0, π) by reciprocity (φd → φd + π leaves fr unchanged).
#[inline]
pub fn fold_phi_d(phi_d: f32) -> f32 {
    if phi_d < 0.0 { phi_d + PI } else { phi_d }
}

/// An isotropic BRDF tabulated over (θh, θd, φd), nodes at bin centres.
#[derive(Clone)]
pub struct HalfDiffTable {
    res: [usize; 3],
    values: Vec<Rgb>,
}

impl HalfDiffTable {
    /// A table of `res = [nθh, nθd, nφd]` with `values[(θh·nθd + θd)·nφd + φd]` (MERL's
    /// order). Values must be finite and non-negative.
    pub fn new(res: [usize; 3], values: Vec<Rgb>) -> Result<Self> {
        if res.contains(&0) {
            bail!("half/difference table resolution {res:?} has an empty axis");
        }
        let n = res[0] * res[1] * res[2];
        if values.len() != n {
            bail!(
                "half/difference table {res:?} needs {n} entries, got {}",
                values.len()
            );
        }
        if let Some(i) = values
            .iter()
            .position(|v| !v.is_finite() || v.min_element() < 0.0)
        {
            bail!("half/difference table entry {i} is {:?}", values[i]);
        }
        Ok(HalfDiffTable { res, values })
    }

    /// Tabulates `f(ωi, ωo)` at the bin centres (with φh = 0).
    pub fn from_fn(res: [usize; 3], f: impl Fn(Vec3, Vec3) -> Rgb) -> Result<Self> {
        let mut values = Vec::with_capacity(res.iter().product());
        for ih in 0..res[0] {
            for id in 0..res[1] {
                for ip in 0..res[2] {
                    let (wi, wo) = from_half_diff(Self::node_of(res, ih, id, ip));
                    values.push(f(wi, wo));
                }
            }
        }
        Self::new(res, values)
    }

    /// Resolution `[nθh, nθd, nφd]`.
    pub fn res(&self) -> [usize; 3] {
        self.res
    }

    /// The stored values in table order.
    pub fn values(&self) -> &[Rgb] {
        &self.values
    }

    fn node_of(res: [usize; 3], ih: usize, id: usize, ip: usize) -> HalfDiff {
        HalfDiff {
            theta_h: theta_h_centre(ih, res[0]),
            phi_h: 0.0,
            theta_d: (id as f32 + 0.5) / res[1] as f32 * FRAC_PI_2,
            phi_d: (ip as f32 + 0.5) / res[2] as f32 * PI,
        }
    }

    /// The half/difference angles of node (θh bin, θd bin, φd bin), with φh = 0.
    pub fn node(&self, ih: usize, id: usize, ip: usize) -> HalfDiff {
        Self::node_of(self.res, ih, id, ip)
    }

    #[inline]
    fn at(&self, ih: usize, id: usize, ip: usize) -> Rgb {
        self.values[(ih * self.res[1] + id) * self.res[2] + ip]
    }

    /// fr at half/difference angles (φh is ignored).
    #[inline]
    pub fn eval_coords(&self, c: HalfDiff, lookup: Lookup) -> Rgb {
        let [nh, nd, np] = self.res;
        let xh = theta_h_bins(c.theta_h, nh);
        let xd = c.theta_d.max(0.0) / FRAC_PI_2 * nd as f32;
        let xp = fold_phi_d(c.phi_d) / PI * np as f32;
        match lookup {
            Lookup::Nearest => {
                // The MERL reference reader's indexing (it clamps φd rather than wrapping).
                let ih = AxisPos::nearest_clamped(xh, nh);
                let id = AxisPos::nearest_clamped(xd, nd);
                let ip = AxisPos::nearest_clamped(xp, np);
                self.at(ih, id, ip)
            }
            Lookup::Interpolated => {
                let h = AxisPos::clamped(xh, nh);
                let d = AxisPos::clamped(xd, nd);
                let p = AxisPos::wrapped(xp, np);
                let mut acc = Rgb::ZERO;
                for (ih, wh) in [(h.i0, 1.0 - h.t), (h.i1, h.t)] {
                    for (id, wd) in [(d.i0, 1.0 - d.t), (d.i1, d.t)] {
                        let w = wh * wd;
                        if w == 0.0 {
                            continue;
                        }
                        acc += self.at(ih, id, p.i0) * (w * (1.0 - p.t))
                            + self.at(ih, id, p.i1) * (w * p.t);
                    }
                }
                acc
            }
        }
    }

    /// fr(ωi, ωo) by lookup in half/difference angles (no hemisphere test).
    #[inline]
    pub fn eval(&self, wi: Vec3, wo: Vec3, lookup: Lookup) -> Rgb {
        let (theta_h, theta_d, phi_d) = half_diff_angles(wi, wo);
        self.eval_coords(
            HalfDiff {
                theta_h,
                phi_h: 0.0,
                theta_d,
                phi_d,
            },
            lookup,
        )
    }
}

/// A summary, not the values.
impl std::fmt::Debug for HalfDiffTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HalfDiffTable")
            .field("res", &self.res)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(theta: f32, phi: f32) -> Vec3 {
        Vec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        )
    }

    #[test]
    fn half_diff_round_trips() {
        for (ti, pi, to, po) in [
            (0.3f32, 0.2f32, 0.7f32, 2.5f32),
            (1.2, -1.0, 0.1, 0.4),
            (0.5, 1.0, 0.5, 1.0 + PI),
        ] {
            let (wi, wo) = (dir(ti, pi), dir(to, po));
            let c = to_half_diff(wi, wo);
            let (a, b) = from_half_diff(c);
            assert!(
                (a - wi).length() < 1e-5 && (b - wo).length() < 1e-5,
                "{c:?}"
            );
        }
        for (ti, pi, to, po) in [(0.3f32, 0.2f32, 0.7f32, 2.5f32), (1.2, -1.0, 0.1, 0.4)] {
            let (wi, wo) = (dir(ti, pi), dir(to, po));
            let c = to_half_diff(wi, wo);
            let (h, d, p) = half_diff_angles(wi, wo);
            assert!((h - c.theta_h).abs() < 1e-5 && (d - c.theta_d).abs() < 1e-5);
            assert!((p - c.phi_d).abs() < 1e-4, "{p} {}", c.phi_d);
        }
        // Mirror pair: θh = 0 and θd = θo.
        let c = to_half_diff(dir(0.6, 0.0), dir(0.6, PI));
        assert!(c.theta_h.abs() < 1e-6 && (c.theta_d - 0.6).abs() < 1e-5);
        // Swapping ωi and ωo shifts φd by π (reciprocity folds it back).
        let c1 = to_half_diff(dir(0.3, 0.2), dir(0.9, 2.0));
        let c2 = to_half_diff(dir(0.9, 2.0), dir(0.3, 0.2));
        assert!((fold_phi_d(c1.phi_d) - fold_phi_d(c2.phi_d)).abs() < 1e-4);
    }

    #[test]
    fn lookups_at_nodes_return_stored_values() {
        let res = [6, 5, 8];
        let values: Vec<Rgb> = (0..240)
            .map(|i| Rgb::new(i as f32, 2.0 * i as f32, 1.0))
            .collect();
        let t = HalfDiffTable::new(res, values).unwrap();
        for ih in 0..6 {
            for id in 0..5 {
                for ip in 0..8 {
                    let want = t.at(ih, id, ip);
                    let c = t.node(ih, id, ip);
                    for lookup in [Lookup::Nearest, Lookup::Interpolated] {
                        let got = t.eval_coords(c, lookup);
                        assert!((got - want).abs().max_element() < 1e-3, "{got} {want}");
                    }
                }
            }
        }
        // Between the last and first φd nodes interpolation wraps.
        let mut c = t.node(2, 2, 0);
        c.phi_d = 0.0;
        let got = t.eval_coords(c, Lookup::Interpolated);
        let want = (t.at(2, 2, 0) + t.at(2, 2, 7)) * 0.5;
        assert!((got - want).abs().max_element() < 1e-3);
    }
}
