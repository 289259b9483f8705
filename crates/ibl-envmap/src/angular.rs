//! Angular maps (Debevec's light-probe format): the mirror-ball picture re-spaced so that the
//! image radius is proportional to the angle from +Z, r = θ/π. The centre holds +Z, the rim −Z,
//! and the whole sphere lies inside the disc. dω/dA = π sin(πr)/r.

use ibl_core::PI;

/// θ(r) of the angular map.
#[inline]
pub fn theta(r: f32) -> f32 {
    PI * r.clamp(0.0, 1.0)
}

/// r(θ) of the angular map.
#[inline]
pub fn rho(theta: f32) -> f32 {
    theta / PI
}
