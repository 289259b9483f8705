//! Merging two mirror-ball views of one scene into one lat-long: the photographer, the camera
//! and the blind spot behind the ball, which every single view shows, are taken from the other
//! view.
//!
//! Each view is a ball map in its own frame: its camera (and photographer) at +Z, the blind
//! spot at −Z. View B's camera is A's turned by `angle_deg` about +Y (counter-clockwise seen
//! from above, as `rotate_y`), so a direction d of A's frame is R_y(−angle)·d in B's; the
//! output is in A's frame, as A alone would give.
//!
//! Each view's weight at a direction θ from its camera is
//! w(θ) = cos(θ/2) · S((θ − front)/blend) · S((π − back − θ)/blend), S = smoothstep:
//! - cos(θ/2) is the ball's sampling density: on an orthographic ball a direction θ from the
//!   camera is seen at image radius r = sin(θ/2), where one pixel spans dθ/dr = 2/cos(θ/2) of
//!   angle radially (the solid angle per pixel is uniform, dω/dA = 4, but near the rim it is
//!   smeared into a thin ring), so the sharper view of a direction wins;
//! - it is exactly zero within `front` of the camera (the photographer and the camera) and
//!   within `back` of the direction away from it (the blind spot, the stand and the rim's
//!   extreme stretch; never less than a perspective ball's invisible cone), rising smoothly over
//!   `blend` so the views blend without seams.
//!
//! A mask (a lat-long in A's frame, the output's, any size; white = 1) multiplies a view's weight
//! by 1 − m: it paints out what that view shows there (a passer-by, a light stand), filled from
//! the other view. Where both weights vanish (only possible with masks) the texels are filled
//! from their surroundings ([`crate::lights::fill_holes`]) and counted.

use crate::convert::Progress;
use crate::envmap::EnvMap;
use crate::grid::Placement;
use anyhow::{Result, bail};
use glam::{Mat3, Vec3, Vec4};
use ibl_core::PI;
use ibl_image::Image;

/// One view: its ball map in its own frame (camera at +Z), the half-angle of the cone around
/// −Z it cannot see at all, and an optional mask.
#[derive(Clone, Copy)]
pub struct View<'a> {
    /// The ball map, in the view's own frame (loaded without rotation).
    pub map: &'a EnvMap,
    /// Half-angle in degrees of the cone around −Z the ball cannot show (0 for an
    /// orthographic ball, fov/2 for a perspective one).
    pub blind_deg: f32,
    /// A lat-long in A's frame (the output's); its luminance in [0, 1] paints this view out.
    pub mask: Option<&'a EnvMap>,
}

/// How to merge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoViewOptions {
    /// B's camera direction is A's turned by this about +Y, degrees counter-clockwise from above.
    pub angle_deg: f32,
    /// Half-angle in degrees around each view's camera direction taken from the other view.
    pub front_deg: f32,
    /// Half-angle in degrees around the direction away from each view's camera taken from
    /// the other view (raised to the view's own blind cone).
    pub back_deg: f32,
    /// Width in degrees over which a weight rises from 0 to full.
    pub blend_deg: f32,
    /// Output lat-long width (height = width / 2).
    pub width: usize,
    /// K: each output texel averages K×K sub-samples.
    pub supersample: usize,
    /// OpenEXR's texel placement (for `.exr` outputs) instead of ours.
    pub openexr: bool,
}

impl Default for TwoViewOptions {
    fn default() -> Self {
        TwoViewOptions {
            angle_deg: 90.0,
            front_deg: 20.0,
            back_deg: 25.0,
            blend_deg: 15.0,
            width: 1024,
            supersample: 4,
            openexr: false,
        }
    }
}

/// The merged lat-long and how many texels neither view could supply.
#[derive(Clone, Debug)]
pub struct Merged {
    /// The lat-long in A's frame.
    pub image: Image,
    /// Texels with zero weight in both views (masked in both), filled from their surroundings.
    pub holes: usize,
}

fn smoothstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The weight of a view at angle `theta` (radians) from its camera direction, with zero cones
/// of half-angles `front` and `back` (radians) and a rise over `blend` (radians).
pub fn view_weight(theta: f32, front: f32, back: f32, blend: f32) -> f32 {
    (0.5 * theta).cos().max(0.0)
        * smoothstep((theta - front) / blend)
        * smoothstep((PI - back - theta) / blend)
}

/// [`view_weight`] at the angle whose cosine is `z`, computed without libm: θ from the
/// polynomial acos ([`ibl_core::trig::acos`], within 2·10⁻⁸), cos(θ/2) = √((1 + z)/2).
#[inline]
fn view_weight_cos(z: f32, front: f32, back: f32, blend: f32) -> f32 {
    let z = z.clamp(-1.0, 1.0);
    let theta = ibl_core::trig::acos(z);
    let rise = smoothstep((theta - front) / blend) * smoothstep((PI - back - theta) / blend);
    if rise == 0.0 {
        return 0.0;
    }
    (0.5 * (1.0 + z)).sqrt() * rise
}

/// (sin, cos) of π·`angle(s)` at the sub-sample coordinates s = coord_to_s(i + offset, n) of
/// every texel i and offset (texel-major): the factors of [`crate::latlong::uv_to_dir`], bit for bit,
/// computed once per axis instead of twice per sub-sample.
fn axis_table(p: Placement, n: usize, off: &[f32], angle: impl Fn(f32) -> f32) -> Vec<(f32, f32)> {
    (0..n)
        .flat_map(|i| off.iter().map(move |&o| (i, o)))
        .map(|(i, o)| ibl_core::trig::sin_cos_pi(angle(p.coord_to_s(i as f32 + o, n))))
        .collect()
}

/// The angles in radians of one view's zero cones: (front, back).
fn cones(v: &View, o: &TwoViewOptions) -> (f32, f32) {
    (
        o.front_deg.to_radians(),
        o.back_deg.max(v.blind_deg).to_radians(),
    )
}

/// Refuses options whose zero cones overlap: some direction would be seen by neither view.
fn check_coverage(a: &View, b: &View, o: &TwoViewOptions) -> Result<()> {
    let finite = [
        o.angle_deg,
        o.front_deg,
        o.back_deg,
        o.blend_deg,
        a.blind_deg,
        b.blind_deg,
    ];
    if !finite.iter().all(|x| x.is_finite()) || o.front_deg < 0.0 || o.back_deg < 0.0 {
        bail!("the merge angles must be finite and the cones non-negative");
    }
    if o.blend_deg <= 0.0 {
        bail!("the blend width {}° must be positive", o.blend_deg);
    }
    let ((fa, ba), (fb, bb)) = (cones(a, o), cones(b, o));
    // The angle between the two camera directions, in [0, π].
    let gamma = o.angle_deg.to_radians().cos().clamp(-1.0, 1.0).acos();
    let ok = gamma > fa + fb && gamma > ba + bb && PI - gamma > fa + bb && PI - gamma > ba + fb;
    if !ok {
        let lo = (fa + fb).max(ba + bb).to_degrees();
        let hi = 180.0 - (fa + bb).max(ba + fb).to_degrees();
        bail!(
            "with cones of {}° (camera) and {}° (blind spot) the views must be between {lo:.0}° and {hi:.0}° apart, not {}°: some directions would be hidden in both",
            o.front_deg,
            o.back_deg.max(a.blind_deg).max(b.blind_deg),
            o.angle_deg
        );
    }
    Ok(())
}

/// Merges views `a` and `b` into a lat-long in A's frame (see the module docs), reporting
/// finished rows to `progress`. The result depends only on the inputs, not on the number of
/// threads.
pub fn merge_views(a: &View, b: &View, o: &TwoViewOptions, progress: Progress) -> Result<Merged> {
    check_coverage(a, b, o)?;
    let (w, k) = (o.width, o.supersample);
    if !(2..=32768).contains(&w) || !w.is_multiple_of(2) {
        bail!("lat-long width {w} must be even and within [2, 32768]");
    }
    if !(1..=64).contains(&k) {
        bail!("supersampling factor {k} is outside [1, 64]");
    }
    let h = w / 2;
    let p = if o.openexr {
        Placement::Endpoints
    } else {
        Placement::Centred
    };
    let b_from_a = Mat3::from_rotation_y(-o.angle_deg.to_radians());
    let ((fa, ba), (fb, bb)) = (cones(a, o), cones(b, o));
    let blend = o.blend_deg.to_radians();
    let off: Vec<f32> = (0..k).map(|s| (s as f32 + 0.5) / k as f32 - 0.5).collect();
    let mask = |v: &View, d: Vec3| {
        v.mask.map_or(1.0, |m| {
            1.0 - ibl_core::luminance(m.eval(d)).clamp(0.0, 1.0)
        })
    };
    // One sub-sample: the weighted mean of the views, or None where neither sees d.
    let merged = |d: Vec3| -> Option<Vec3> {
        let db = b_from_a * d;
        let wa = view_weight_cos(d.z, fa, ba, blend) * mask(a, d);
        let wb = view_weight_cos(db.z, fb, bb, blend) * mask(b, d);
        let mut acc = Vec3::ZERO;
        if wa > 0.0 {
            acc += wa * a.map.eval(d);
        }
        if wb > 0.0 {
            acc += wb * b.map.eval(db);
        }
        (wa + wb > 0.0).then(|| acc / (wa + wb))
    };
    // uv_to_dir's factors: sin/cos of π·v and of π·(1 − 2u).
    let rows = axis_table(p, h, &off, |v| v);
    let cols = axis_table(p, w, &off, |u| 1.0 - 2.0 * u);
    // Texels no view sees get alpha 0 (counted and filled below), the others 1.
    let mut img = crate::convert::tiled_image(w, h, progress, |i, j| {
        let (mut acc, mut n) = (Vec3::ZERO, 0usize);
        for &(st, ct) in &rows[j * k..(j + 1) * k] {
            for &(sp, cp) in &cols[i * k..(i + 1) * k] {
                if let Some(v) = merged(Vec3::new(st * sp, ct, st * cp)) {
                    acc += v;
                    n += 1;
                }
            }
        }
        if n > 0 {
            (acc / n as f32).extend(1.0)
        } else {
            Vec4::ZERO
        }
    })?;
    let known: Vec<bool> = img.pixels.iter().map(|p| p.w > 0.0).collect();
    let holes = known.iter().filter(|&&k| !k).count();
    if holes > 0 {
        let mut rgb: Vec<Vec3> = img.pixels.iter().map(|p| p.truncate()).collect();
        crate::lights::fill_holes(&mut rgb, &known, w, h);
        for (p, v) in img.pixels.iter_mut().zip(rgb) {
            *p = v.extend(1.0);
        }
    }
    Ok(Merged { image: img, holes })
}
