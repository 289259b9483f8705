//! Linear RGB colours and the sRGB transfer curve.
//!
//! Colours are linear Rec.709/sRGB primaries stored in a [`glam::Vec3`]; that keeps arithmetic
//! on colours as cheap and as readable as on vectors.

use glam::Vec3;

/// A linear RGB triple (Rec.709 primaries).
pub type Rgb = Vec3;

/// Relative luminance Y of a linear Rec.709 colour; the quantity importance samplers follow.
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Decodes one sRGB-encoded channel in [0, 1] to linear (IEC 61966-2-1).
#[inline]
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Encodes one linear channel to sRGB in [0, 1] (clamping outside values).
#[inline]
pub fn linear_to_srgb(v: f32) -> f32 {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// The 256-entry table that decodes an 8-bit sRGB value to linear, built once per call site
/// that needs many lookups (texture and photo decoding).
pub fn srgb8_to_linear_table() -> [f32; 256] {
    let mut t = [0.0; 256];
    for (i, v) in t.iter_mut().enumerate() {
        *v = srgb_to_linear(i as f32 / 255.0);
    }
    t
}

/// Encodes a linear channel to an 8-bit sRGB value, rounding to nearest.
#[inline]
pub fn linear_to_srgb8(v: f32) -> u8 {
    (linear_to_srgb(v) * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips_every_8bit_value() {
        let table = srgb8_to_linear_table();
        for (i, &lin) in table.iter().enumerate() {
            assert_eq!(linear_to_srgb8(lin) as usize, i);
        }
        assert_eq!(table[0], 0.0);
        assert!((table[255] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn luminance_of_white_is_one() {
        assert!((luminance(Rgb::ONE) - 1.0).abs() < 1e-6);
    }
}
