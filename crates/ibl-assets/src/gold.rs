//! `scenes/materials/gold.ibrdf`: a measured-style material. A known function (a
//! Schlick-Fresnel-tinted GGX lobe, α = 0.18, plus a faint diffuse term) is sampled into MERL's
//! layout, read back as MERL data and re-tabulated as `brdf-pack pack --from merl --layout
//! half-diff --res 90,32,64 --precision f16` does, so the shipped pack went through the same
//! import path as a real measurement.

use anyhow::Result;
use ibl_brdf::merl::{self, PHI_D_RES, THETA_D_RES, THETA_H_RES};
use ibl_brdf::pack::{self, Precision, Source};
use ibl_brdf::{HalfDiffTable, Lookup, Table};
use ibl_core::{Rgb, Vec3};

/// The pack's resolution (θh, θd, φd).
const RES: [usize; 3] = [90, 32, 64];

/// fr(ωi, ωo) of the gold: Fresnel-tinted GGX plus a small diffuse floor.
fn gold(wi: Vec3, wo: Vec3) -> Rgb {
    let f0 = Rgb::new(1.0, 0.78, 0.34);
    let alpha = 0.18f32;
    if wi.z <= 0.0 || wo.z <= 0.0 {
        return Rgb::ZERO;
    }
    let h = (wi + wo).normalize();
    let a2 = alpha * alpha;
    let d = a2 / (std::f32::consts::PI * (h.z * h.z * (a2 - 1.0) + 1.0).powi(2));
    let g1 = |w: Vec3| 2.0 * w.z / (w.z + (a2 + (1.0 - a2) * w.z * w.z).sqrt());
    let fresnel = f0 + (Rgb::ONE - f0) * (1.0 - wi.dot(h)).powi(5);
    fresnel * (d * g1(wi) * g1(wo) / (4.0 * wi.z * wo.z)) + Rgb::new(0.02, 0.015, 0.005)
}

/// The bytes of a MERL `.binary` file of [`gold`] (what `merl::write_fn` would write).
fn merl_bytes() -> Vec<u8> {
    let dims = [THETA_H_RES, THETA_D_RES, PHI_D_RES].map(|d| d as i32);
    let values = merl::raw_from_fn(gold);
    let mut bytes = Vec::with_capacity(12 + 8 * values.len());
    bytes.extend(dims.iter().flat_map(|d| d.to_le_bytes()));
    bytes.extend(values.iter().flat_map(|v| v.to_le_bytes()));
    bytes
}

/// The bytes of `gold.ibrdf`.
pub fn gold_pack() -> Result<Vec<u8>> {
    let m = merl::parse(&merl_bytes())?;
    let t = m.table;
    let table = HalfDiffTable::from_fn(RES, |wi, wo| t.eval(wi, wo, Lookup::Interpolated))?;
    pack::encode(
        &Table::HalfDiff(table),
        Precision::F16,
        Source::Merl,
        m.no_data_entries,
    )
}
