//! OpenGL-oriented faces packed into one image: horizontal cross (4×3), vertical cross (3×4)
//! and 6×1 strip.
//!
//! ```text
//!  horizontal 4×3        vertical 3×4          strip 6×1
//!  .  +Y  .   .          .  +Y  .              +X −X +Y −Y +Z −Z
//!  −X +Z  +X  −Z         −X +Z  +X
//!  .  −Y  .   .          .  −Y  .
//!                        .  −Z* .    (* rotated 180°)
//! ```

use crate::grid::Grid;
use anyhow::{Result, bail};
use glam::Vec4;
use ibl_image::Image;

/// The three single-image layouts of OpenGL faces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CrossLayout {
    /// 4×3 faces.
    Horizontal,
    /// 3×4 faces, −Z rotated 180°.
    Vertical,
    /// 6×1 faces.
    Strip,
}

impl CrossLayout {
    /// The layout fitting an image size, if any.
    pub fn of_size(w: usize, h: usize) -> Option<(CrossLayout, usize)> {
        if 3 * w == 4 * h && w.is_multiple_of(4) {
            Some((CrossLayout::Horizontal, w / 4))
        } else if 4 * w == 3 * h && w.is_multiple_of(3) {
            Some((CrossLayout::Vertical, w / 3))
        } else if w == 6 * h {
            Some((CrossLayout::Strip, h))
        } else {
            None
        }
    }

    /// (column, row) of each face, +X … −Z, in face units.
    pub fn cells(self) -> [(usize, usize); 6] {
        match self {
            CrossLayout::Horizontal => [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (3, 1)],
            CrossLayout::Vertical => [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (1, 3)],
            CrossLayout::Strip => [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0)],
        }
    }

    /// The image size in faces.
    pub fn faces_across_down(self) -> (usize, usize) {
        match self {
            CrossLayout::Horizontal => (4, 3),
            CrossLayout::Vertical => (3, 4),
            CrossLayout::Strip => (6, 1),
        }
    }

    fn rotated(self, face: usize) -> bool {
        self == CrossLayout::Vertical && face == 5
    }
}

fn rotate_180(g: &Grid) -> Grid {
    let mut out = g.clone();
    out.data.reverse();
    out
}

/// Splits a cross or strip into six OpenGL-oriented faces; a face region that is fully
/// transparent, or constant and equal to the unused background, is reported as missing.
pub fn split(img: &Image) -> Result<Vec<Grid>> {
    let Some((layout, n)) = CrossLayout::of_size(img.width, img.height) else {
        bail!(
            "wrong aspect ratio for a cube cross: {}×{} is neither a 4:3 or 3:4 cross nor a 6:1 strip of square faces",
            img.width,
            img.height
        );
    };
    let cells = layout.cells();
    // The background: the first unused cell's first pixel, if the layout has unused cells.
    let (fa, fd) = layout.faces_across_down();
    let unused = (0..fd)
        .flat_map(|r| (0..fa).map(move |c| (c, r)))
        .find(|cr| !cells.contains(cr));
    let background: Option<Vec4> = unused.map(|(c, r)| img.get(c * n, r * n));
    let names = ["+X", "−X", "+Y", "−Y", "+Z", "−Z"];
    let mut faces = Vec::with_capacity(6);
    for (f, &(c, r)) in cells.iter().enumerate() {
        let (x0, y0) = (c * n, r * n);
        let first = img.get(x0, y0);
        let mut transparent = true;
        let mut constant = true;
        for y in y0..y0 + n {
            for x in x0..x0 + n {
                let p = img.get(x, y);
                transparent &= p.w == 0.0;
                constant &= p == first;
            }
        }
        if transparent || (constant && background == Some(first)) {
            bail!(
                "the {layout:?} cross has no {} face (its cell at column {c}, row {r} is empty)",
                names[f]
            );
        }
        let g = Grid::from_image_rect(img, x0, y0, n, n);
        faces.push(if layout.rotated(f) { rotate_180(&g) } else { g });
    }
    Ok(faces)
}

/// Packs six OpenGL-oriented faces into a horizontal cross (unused cells black, alpha 0).
pub fn pack(faces: &[Grid], layout: CrossLayout) -> Result<Image> {
    let n = faces[0].w;
    let (fa, fd) = layout.faces_across_down();
    let mut img = Image::new(fa * n, fd * n)?;
    for (f, &(c, r)) in layout.cells().iter().enumerate() {
        let g = if layout.rotated(f) {
            rotate_180(&faces[f])
        } else {
            faces[f].clone()
        };
        for y in 0..n {
            for x in 0..n {
                img.set(c * n + x, r * n + y, g.at(x, y).extend(1.0));
            }
        }
    }
    Ok(img)
}
