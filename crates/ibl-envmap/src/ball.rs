//! Loading a photographed mirror ball: where the ball is in the photo (inscribed, an explicit
//! crop, or detected), how it was seen (orthographic or a perspective field of view), and how
//! much light the chrome loses (its reflectance). The one loader envmap-convert and the
//! renderer's `[environment]` both use, so a scene and the tool unwrap a photo identically.

use crate::detect::{self, BallFit};
use crate::envmap::{BallView, EnvMap};
use crate::mapping::Mapping;
use crate::transform::Transform;
use anyhow::{Context, Result, bail};
use glam::{Vec2, Vec3};
use ibl_image::Image;
use rayon::prelude::*;
use std::path::Path;

/// How to read a ball photo (all optional: by default the disc is inscribed in a square
/// photo, orthographic, a perfect mirror).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BallOptions {
    /// The disc's centre and radius in pixels, (CX, CY, R).
    pub crop: Option<(f32, f32, f32)>,
    /// Find the disc with [`detect::fit_ball`] (refused when the photo shows no clear circle).
    pub detect: bool,
    /// The full angle the ball subtends from the camera (perspective correction).
    pub fov_deg: Option<f32>,
    /// The chrome's reflectance per channel (≈ 0.6–0.7 for a chrome ball): radiance is divided
    /// by it, so that the map holds what arrived at the ball, not what it reflected.
    pub reflectance: Option<Vec3>,
}

impl BallOptions {
    /// Whether any option says the input is a ball photo.
    pub fn any(&self) -> bool {
        self.crop.is_some() || self.detect || self.fov_deg.is_some() || self.reflectance.is_some()
    }
}

/// Loads `path` as a disc map (`mapping` mirror ball or angular) placed by `opts`; calls
/// `on_fit` with the detector's fit when it ran (a front end reports it).
pub fn load_ball(
    path: &Path,
    mapping: Mapping,
    opts: &BallOptions,
    t: &Transform,
    on_fit: &mut dyn FnMut(&BallFit),
) -> Result<EnvMap> {
    let img = ibl_image::read(path)?.image;
    ball_from_image(img, mapping, opts, t, on_fit)
        .with_context(|| format!("{mapping} {}", path.display()))
}

/// [`load_ball`] of an image in memory.
pub fn ball_from_image(
    mut img: Image,
    mapping: Mapping,
    opts: &BallOptions,
    t: &Transform,
    on_fit: &mut dyn FnMut(&BallFit),
) -> Result<EnvMap> {
    let mut view = BallView::inscribed(img.width, img.height);
    match (opts.crop, opts.detect) {
        (Some(_), true) => bail!("give either a crop or detection, not both"),
        (Some((cx, cy, r)), false) => {
            view.centre = Vec2::new(cx, cy);
            view.radius = r;
        }
        (None, true) => {
            let fit = detect::fit_ball(&img).context("cannot find the ball")?;
            on_fit(&fit);
            view.centre = fit.centre;
            view.radius = fit.radius;
        }
        (None, false) if img.width != img.height => bail!(
            "a {}×{} ball photo is not square: give a crop (CX,CY,R) or detection",
            img.width,
            img.height
        ),
        (None, false) => {}
    }
    view.fov_deg = opts.fov_deg;
    if let Some(r) = opts.reflectance {
        if !(r.is_finite() && r.min_element() > 0.0 && r.max_element() <= 1.0) {
            bail!("ball reflectance {r} must lie in (0, 1] per channel");
        }
        let inv = r.recip().extend(1.0);
        img.pixels.par_iter_mut().for_each(|p| *p *= inv);
    }
    EnvMap::from_disc_owned(img, mapping, view, t)
}
