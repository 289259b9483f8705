//! Analytic spheres: exact hits with a numerically robust quadratic.
//!
//! The ambient-occlusion tests compare against closed forms such as 1 − r³/D³, so spheres are
//! intersected exactly rather than tessellated. The solver follows Ray Tracing Gems ch. 7
//! ("Precision Improvements for Ray/Sphere Intersection"): the discriminant is computed from
//! the squared distance between the centre and the ray line (no cancellation of two large
//! terms), and the two roots come from the stable `q` formulation (no `−b ± √Δ` cancellation).

use glam::Vec3A;

/// A sphere given by centre and radius (scene units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre.
    pub center: glam::Vec3,
    /// Radius; spheres with a radius that is not finite and positive are ignored by the build.
    pub radius: f32,
}

impl Sphere {
    /// Whether the sphere can be hit at all (finite centre, finite positive radius).
    pub(crate) fn is_valid(&self) -> bool {
        self.center.is_finite() && self.radius.is_finite() && self.radius > 0.0
    }
}

/// The two ray parameters where the line `o + t·d` meets the sphere, in increasing order, or
/// `None` when it misses. `d` need not be unit length.
#[inline]
pub(crate) fn sphere_roots(center: Vec3A, radius: f32, o: Vec3A, d: Vec3A) -> Option<(f32, f32)> {
    let a = d.dot(d);
    let f = o - center;
    let b = -f.dot(d); // b' = −b/2
    // a·(the vector from the centre to the closest point of the line), so that a miss — most
    // shadow rays — is decided without a division: Δ/a = r² − |f + (b'/a) d|², i.e.
    // a·Δ = a²r² − |a f + b' d|².
    let la = f * a + d * b;
    let disc_a = a * a * (radius * radius) - la.dot(la);
    if disc_a < 0.0 || disc_a.is_nan() {
        return None;
    }
    let disc = disc_a / a;
    let c = f.dot(f) - radius * radius;
    let q = b + disc.sqrt().copysign(b);
    if q == 0.0 {
        // Only when b' = 0 and Δ = 0: the ray starts on the sphere and grazes it.
        return Some((0.0, 0.0));
    }
    let t0 = c / q;
    let t1 = q / a;
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

/// The nearest root in `[tmin, tmax]`, if any.
#[inline]
pub(crate) fn intersect_sphere(
    center: Vec3A,
    radius: f32,
    o: Vec3A,
    d: Vec3A,
    tmin: f32,
    tmax: f32,
) -> Option<f32> {
    let (t0, t1) = sphere_roots(center, radius, o, d)?;
    if t0 >= tmin && t0 <= tmax {
        Some(t0)
    } else if t1 >= tmin && t1 <= tmax {
        Some(t1)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::vec3a;

    #[test]
    fn roots_of_a_unit_sphere_from_outside_and_inside() {
        let (t0, t1) = sphere_roots(Vec3A::ZERO, 1.0, vec3a(0.0, 0.0, -3.0), Vec3A::Z).unwrap();
        assert!((t0 - 2.0).abs() < 1e-6 && (t1 - 4.0).abs() < 1e-6);
        let (t0, t1) = sphere_roots(Vec3A::ZERO, 1.0, Vec3A::ZERO, Vec3A::X).unwrap();
        assert!((t0 + 1.0).abs() < 1e-6 && (t1 - 1.0).abs() < 1e-6);
        assert!(sphere_roots(Vec3A::ZERO, 1.0, vec3a(0.0, 1.5, -3.0), Vec3A::Z).is_none());
    }

    #[test]
    fn far_small_sphere_is_hit_precisely() {
        // The naive quadratic loses most digits here (b² ≈ 4·10⁸, Δ ≈ 10⁻⁶·a).
        let c = vec3a(0.0, 0.0, 2.0e4);
        let t = intersect_sphere(c, 1e-3, Vec3A::ZERO, Vec3A::Z, 0.0, f32::INFINITY).unwrap();
        assert!((t - (2.0e4 - 1e-3)).abs() < 2e-3, "t = {t}");
        // Off-axis by 0.9 r still hits, by 1.1 r misses.
        let o = vec3a(0.9e-3, 0.0, 0.0);
        assert!(intersect_sphere(c, 1e-3, o, Vec3A::Z, 0.0, f32::INFINITY).is_some());
        let o = vec3a(1.1e-3, 0.0, 0.0);
        assert!(intersect_sphere(c, 1e-3, o, Vec3A::Z, 0.0, f32::INFINITY).is_none());
    }
}
