//! Mirror balls: a photograph of a chrome sphere.
//!
//! Orthographic view (the default): image point (x, y) ∈ unit disc, y up; the ball normal is
//! n = (x, y, √(1 − r²)); the environment direction is the view ray (0, 0, −1) reflected about
//! n, which makes the angle from +Z θ = 2·asin r and keeps the azimuth of (x, y). The disc centre
//! sees +Z (back toward the camera), the rim −Z. Area maps to solid angle uniformly:
//! dω/dA = 4 on the unit disc.
//!
//! Perspective view (`--ball-fov`): a pinhole camera at distance D = 1/sin(fov/2) from a unit
//! ball, the disc being the ball's silhouette; θ(r) has no closed-form inverse, so it is
//! tabulated finely and interpolated linearly — piecewise linear both ways, so the forward and
//! inverse maps (and the sampler's Jacobian) stay exactly consistent. Its rim reflects
//! θ_max = π − fov/2: a cone of that half-angle around −Z is invisible to the camera.

/// θ(r) of the orthographic mirror ball.
#[inline]
pub fn theta_ortho(r: f32) -> f32 {
    2.0 * r.clamp(0.0, 1.0).asin()
}

/// r(θ) of the orthographic mirror ball.
#[inline]
pub fn rho_ortho(theta: f32) -> f32 {
    (0.5 * theta).sin()
}

/// θ at image radii r_k = k/n (k = 0..=n) of a perspective view of a unit mirror ball that
/// subtends `fov_deg` (full angle) as seen from the camera.
pub fn perspective_table(fov_deg: f32, n: usize) -> Vec<f32> {
    let half = (fov_deg as f64).to_radians() * 0.5;
    let dist = 1.0 / half.sin();
    let tan_max = half.tan();
    (0..=n)
        .map(|k| {
            let rho = k as f64 / n as f64;
            let alpha = (rho * tan_max).atan();
            // Camera at (0, 0, D) looking down −Z; ray in the xz plane.
            let (sa, ca) = alpha.sin_cos();
            let v = [sa, -ca];
            let ov = -dist * ca;
            let disc = (ov * ov - (dist * dist - 1.0)).max(0.0);
            let t = -ov - disc.sqrt();
            let p = [t * v[0], dist + t * v[1]];
            let vn = v[0] * p[0] + v[1] * p[1];
            let rz = v[1] - 2.0 * vn * p[1];
            rz.clamp(-1.0, 1.0).acos() as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_far_camera_approaches_the_orthographic_ball() {
        let t = perspective_table(0.01, 100);
        for (k, &th) in t.iter().enumerate() {
            assert!(
                (th - theta_ortho(k as f32 / 100.0)).abs() < 2e-3,
                "{k}: {th}"
            );
        }
        let t = perspective_table(30.0, 1000);
        assert!((t[1000] - (std::f32::consts::PI - 15f32.to_radians())).abs() < 1e-3);
        assert!(t.windows(2).all(|w| w[1] > w[0]));
    }
}
