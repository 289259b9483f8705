//! Display tone curves: scene-linear RGB (after exposure) to display-linear RGB in [0, 1],
//! which the PNG writer then encodes as sRGB.
//!
//! Each curve is a small pure function with its published constants, so that a PNG can be
//! compared with the same curve elsewhere (a shader, Blender's AgX view):
//! - [`Tonemap::Clamp`]: the identity, clamped to [0, 1] by the sRGB encoder (the default; the
//!   PNGs `render` always wrote).
//! - [`Tonemap::Aces`]: Krzysztof Narkowicz's fit of the ACES RRT+ODT (2016, "ACES Filmic Tone
//!   Mapping Curve"), per channel, as published: without the 0.6 pre-scale his note suggests
//!   (use `--exposure -0.74` for it).
//! - [`Tonemap::Agx`]: Troy Sobotka's AgX base look in Benjamin Wrensch's minimal form (the
//!   "inset" matrix, log2 encoding over [−12.47393, 4.026069] EV, the 6th-order sigmoid fit,
//!   the inverse matrix and the 2.2 power), with black clamped to 0 (the fit's −0.00232 at 0).

use glam::{Mat3, Vec3};

/// A display tone curve for 8-bit output.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Tonemap {
    /// Values above 1 clip (today's PNG output).
    #[default]
    Clamp,
    /// Narkowicz's ACES filmic fit.
    Aces,
    /// AgX (Sobotka), minimal form (Wrensch).
    Agx,
}

impl Tonemap {
    /// Maps scene-linear RGB to display-linear RGB (Clamp returns its input: the sRGB encoder
    /// clamps).
    pub fn apply(self, rgb: Vec3) -> Vec3 {
        match self {
            Tonemap::Clamp => rgb,
            Tonemap::Aces => Vec3::new(aces(rgb.x), aces(rgb.y), aces(rgb.z)),
            Tonemap::Agx => agx(rgb),
        }
    }

    /// The curve's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Tonemap::Clamp => "clamp",
            Tonemap::Aces => "aces",
            Tonemap::Agx => "agx",
        }
    }
}

impl std::str::FromStr for Tonemap {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> anyhow::Result<Tonemap> {
        match s {
            "clamp" => Ok(Tonemap::Clamp),
            "aces" => Ok(Tonemap::Aces),
            "agx" => Ok(Tonemap::Agx),
            _ => anyhow::bail!("unknown tone curve `{s}` (expected clamp, aces or agx)"),
        }
    }
}

/// Narkowicz's ACES fit x(2.51x + 0.03) / (x(2.43x + 0.59) + 0.14), clamped to [0, 1]
/// (negative and NaN inputs give 0).
pub fn aces(x: f32) -> f32 {
    let x = x.max(0.0);
    let y = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14);
    if y.is_nan() { 1.0 } else { y.clamp(0.0, 1.0) }
}

/// AgX's log2 range, EV relative to 1: [`AGX_MIN_EV`, `AGX_MAX_EV`] maps to [0, 1].
const AGX_MIN_EV: f32 = -12.47393;
/// See [`AGX_MIN_EV`].
const AGX_MAX_EV: f32 = 4.026069;

/// AgX's inset matrix (Wrensch's `agx_mat`, written by columns as in his GLSL).
// The published digits, verbatim (f32 rounds them), so they can be checked against the source.
#[allow(clippy::excessive_precision)]
fn agx_inset() -> Mat3 {
    Mat3::from_cols(
        Vec3::new(0.842479062253094, 0.0423282422610123, 0.0423756549057051),
        Vec3::new(0.0784335999999992, 0.878468636469772, 0.0784336),
        Vec3::new(0.0792237451477643, 0.0791661274605434, 0.879142973793104),
    )
}

/// The inverse matrix of the display transform (Wrensch's `agx_mat_inv`, by columns).
#[allow(clippy::excessive_precision)]
fn agx_outset() -> Mat3 {
    Mat3::from_cols(
        Vec3::new(1.19687900512017, -0.0528968517574562, -0.0529716355144438),
        Vec3::new(-0.0980208811401368, 1.15190312990417, -0.0980434501171241),
        Vec3::new(-0.0990297440797205, -0.0989611768448433, 1.15107367264116),
    )
}

/// Wrensch's 6th-order polynomial fit of AgX's default-contrast sigmoid on [0, 1].
pub fn agx_contrast(x: f32) -> f32 {
    let x2 = x * x;
    let x4 = x2 * x2;
    15.5 * x4 * x2 - 40.14 * x4 * x + 31.96 * x4 - 6.868 * x2 * x + 0.4298 * x2 + 0.1191 * x
        - 0.00232
}

/// AgX base look: inset, log2 encoding, sigmoid, outset, 2.2 power; output in [0, 1].
pub fn agx(rgb: Vec3) -> Vec3 {
    let v = agx_inset() * rgb.max(Vec3::ZERO);
    let encode = |c: f32| {
        // log2(0) = −inf clamps to the bottom of the range, as the shader's clamp does.
        let ev = c.log2().clamp(AGX_MIN_EV, AGX_MAX_EV);
        agx_contrast((ev - AGX_MIN_EV) / (AGX_MAX_EV - AGX_MIN_EV))
    };
    let v = Vec3::new(encode(v.x), encode(v.y), encode(v.z));
    let v = (agx_outset() * v).clamp(Vec3::ZERO, Vec3::ONE);
    Vec3::new(v.x.powf(2.2), v.y.powf(2.2), v.z.powf(2.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values of the published curves, evaluated in double precision outside this code
    /// (Python, from the constants in the papers' shader code).
    #[test]
    fn known_values() {
        assert_eq!(aces(0.0), 0.0);
        assert!((aces(1.0) - 2.54 / 3.16).abs() < 1e-6);
        assert!((aces(0.18) - 0.266_898_9).abs() < 1e-6);
        assert_eq!(aces(1e6), 1.0);
        assert_eq!(aces(f32::INFINITY), 1.0);
        assert_eq!(agx(Vec3::ZERO), Vec3::ZERO);
        let grey = agx(Vec3::splat(0.18));
        for (c, want) in grey
            .to_array()
            .into_iter()
            .zip([0.214_467, 0.214_533, 0.214_537])
        {
            assert!((c - want).abs() < 2e-5, "{grey}");
        }
        let red = agx(Vec3::X);
        for (c, want) in red
            .to_array()
            .into_iter()
            .zip([0.719_417, 0.039_488, 0.039_550])
        {
            assert!((c - want).abs() < 2e-5, "{red}");
        }
        // The sigmoid fit's ends: −0.00232 at 0, 0.99858 at 1.
        assert!((agx_contrast(0.0) + 0.00232).abs() < 1e-7);
        assert!((agx_contrast(1.0) - 0.99858).abs() < 2e-5);
    }

    #[test]
    fn curves_are_monotone_and_bounded() {
        for t in [Tonemap::Aces, Tonemap::Agx] {
            let mut last = 0.0;
            // Grey from 2^-16 to 2^8 in 1/16-stop steps.
            for k in -256..=128 {
                let x = (k as f32 / 16.0).exp2();
                let y = t.apply(Vec3::splat(x));
                assert!(
                    y.min_element() >= 0.0 && y.max_element() <= 1.0,
                    "{t:?} {x}: {y}"
                );
                assert!(y.x >= last, "{t:?} falls at {x}: {} < {last}", y.x);
                last = y.x;
            }
            assert!(last > 0.99, "{t:?} saturates to {last}");
        }
        assert_eq!(
            Tonemap::Clamp.apply(Vec3::new(2.0, 0.5, -1.0)),
            Vec3::new(2.0, 0.5, -1.0)
        );
    }

    #[test]
    fn names_round_trip() {
        for t in [Tonemap::Clamp, Tonemap::Aces, Tonemap::Agx] {
            assert_eq!(t.name().parse::<Tonemap>().unwrap(), t);
        }
        assert!("filmic".parse::<Tonemap>().is_err());
    }
}
