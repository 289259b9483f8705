//! The names of the parameterizations, as scene files and `envmap-convert` spell them.

use anyhow::bail;
use std::fmt;
use std::str::FromStr;

/// How an environment map is laid out in its image file(s). See `docs/envmap.md`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mapping {
    /// Equirectangular, 2:1, OpenEXR's convention (centre = +Z, top = +Y).
    LatLong,
    /// OpenEXR's one-image cube (w × 6w, +X −X +Y −Y +Z −Z top to bottom, OpenEXR face
    /// orientation).
    Cube,
    /// Six separate files in OpenGL face orientation, named `…px…` … `…nz…` or
    /// `…posx…` … `…negz…`.
    Faces,
    /// One image of OpenGL-oriented faces: a horizontal cross (4×3), a vertical cross (3×4,
    /// −Z rotated 180°) or a 6×1 strip (+X −X +Y −Y +Z −Z left to right).
    Cross,
    /// Photograph of a chrome ball, the disc inscribed in the image (orthographic).
    MirrorBall,
    /// Debevec's angular map (r = θ/π), the disc inscribed in the image.
    Angular,
}

impl Mapping {
    /// Every mapping, in the order of the docs.
    pub const ALL: [Mapping; 6] = [
        Mapping::LatLong,
        Mapping::Cube,
        Mapping::Faces,
        Mapping::Cross,
        Mapping::MirrorBall,
        Mapping::Angular,
    ];

    /// The name used in scene files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Mapping::LatLong => "latlong",
            Mapping::Cube => "cube",
            Mapping::Faces => "faces",
            Mapping::Cross => "cross",
            Mapping::MirrorBall => "mirrorball",
            Mapping::Angular => "angular",
        }
    }
}

impl fmt::Display for Mapping {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Mapping {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> anyhow::Result<Mapping> {
        let l = s.to_ascii_lowercase();
        for m in Mapping::ALL {
            if m.name() == l {
                return Ok(m);
            }
        }
        bail!(
            "unknown environment-map kind {s:?}: expected latlong, cube, faces, cross, mirrorball or angular"
        )
    }
}
