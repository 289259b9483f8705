//! One interface over every stored parameterization: lookups, and the sampling grid
//! ("sheets" of cells over normalized coordinates st ∈ [0, 1]², with the exact map from cell
//! coordinates to directions and its Jacobian) that [`crate::sampling`] builds on.

use crate::cube::{self, Cube};
use crate::disc::Disc;
use crate::grid::Placement;
use crate::latlong::{self, LatLong};
use glam::{Vec2, Vec3, Vec4};
use ibl_core::luminance;

/// A stored map in one of the three geometric families.
#[derive(Clone, Debug)]
pub enum Chart {
    /// Equirectangular.
    LatLong(LatLong),
    /// Six faces.
    Cube(Cube),
    /// Mirror ball or angular map.
    Disc(Disc),
}

impl Chart {
    /// Filtered radiance arriving from map direction `d` (unit).
    #[inline]
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        match self {
            Chart::LatLong(m) => m.lookup(d),
            Chart::Cube(m) => m.lookup(d),
            Chart::Disc(m) => m.lookup(d),
        }
    }

    /// [`Self::lookup`] of four map directions in lanes (lane l = (dx[l], dy[l], dz[l])), bit
    /// for bit; a mirror ball projects the four at once ([`Disc::lookup_x4`]).
    #[inline]
    pub fn lookup_x4(&self, dx: Vec4, dy: Vec4, dz: Vec4) -> [Vec3; 4] {
        match self {
            Chart::Disc(m) => m.lookup_x4(dx, dy, dz),
            _ => std::array::from_fn(|l| self.lookup(Vec3::new(dx[l], dy[l], dz[l]))),
        }
    }

    /// Filtered radiance at cell coordinates `st` of `sheet` (what [`Self::lookup`] returns
    /// for the direction [`Self::st_to_dir`] gives, without mapping back).
    #[inline]
    pub fn lookup_st(&self, sheet: usize, st: Vec2) -> Vec3 {
        match self {
            Chart::LatLong(m) => m.lookup_uv(st),
            Chart::Cube(m) => m.lookup_face(sheet, st),
            Chart::Disc(m) => m.lookup_xy(m.st_to_xy(st)),
        }
    }

    /// Sampling grid: (cells across, cells down, sheets).
    pub fn grid_dims(&self) -> (usize, usize, usize) {
        match self {
            Chart::LatLong(m) => (m.grid.w, m.grid.h, 1),
            Chart::Cube(m) => (m.n, m.n, 6),
            Chart::Disc(m) => (m.grid.w, m.grid.h, 1),
        }
    }

    /// The direction at cell coordinates `st` of `sheet` (`None` outside a disc).
    #[inline]
    pub fn st_to_dir(&self, sheet: usize, st: Vec2) -> Option<Vec3> {
        match self {
            Chart::LatLong(_) => Some(latlong::uv_to_dir(st)),
            Chart::Cube(_) => Some(cube::face_to_dir(sheet, st)),
            Chart::Disc(m) => m.xy_to_dir(m.st_to_xy(st)),
        }
    }

    /// [`Self::st_to_dir`] and [`Self::jacobian`] at once (lat-long shares sin θ).
    #[inline]
    pub fn st_to_dir_jacobian(&self, sheet: usize, st: Vec2) -> Option<(Vec3, f32)> {
        match self {
            Chart::LatLong(_) => Some(latlong::uv_to_dir_jacobian(st)),
            _ => Some((self.st_to_dir(sheet, st)?, self.jacobian(st))),
        }
    }

    /// The sheet and cell coordinates of a direction (`None` where the map has no data).
    #[inline]
    pub fn dir_to_st(&self, d: Vec3) -> Option<(usize, Vec2)> {
        match self {
            Chart::LatLong(_) => Some((0, latlong::dir_to_uv(d))),
            Chart::Cube(_) => Some(cube::dir_to_face(d)),
            Chart::Disc(m) => m.dir_to_xy(d).map(|xy| (0, m.xy_to_st(xy))),
        }
    }

    /// [`Self::dir_to_st`] and the [`Self::jacobian`] there, as the pdf of a direction needs
    /// them (for lat-long without evaluating a sine).
    #[inline]
    pub fn dir_to_st_jacobian(&self, d: Vec3) -> Option<(usize, Vec2, f32)> {
        match self {
            Chart::LatLong(_) => {
                let (st, jac) = latlong::dir_to_uv_jacobian(d);
                Some((0, st, jac))
            }
            _ => {
                let (sheet, st) = self.dir_to_st(d)?;
                Some((sheet, st, self.jacobian(st)))
            }
        }
    }

    /// dω / d(st) at `st`.
    #[inline]
    pub fn jacobian(&self, st: Vec2) -> f32 {
        match self {
            Chart::LatLong(_) => latlong::jacobian(st),
            Chart::Cube(_) => cube::jacobian(st),
            Chart::Disc(m) => m.jacobian(st),
        }
    }

    /// Whether `st` carries data (inside the disc).
    #[inline]
    pub fn st_valid(&self, st: Vec2) -> bool {
        match self {
            Chart::Disc(m) => {
                m.st_to_xy(st).length_squared() <= 1.0
                    && st.cmpge(Vec2::ZERO).all()
                    && st.cmplt(Vec2::ONE).all()
            }
            _ => true,
        }
    }

    /// Whether cells can be partly outside the valid region (discs).
    pub fn has_partial_cells(&self) -> bool {
        matches!(self, Chart::Disc(_))
    }

    /// The st-area of cell (i, j)'s valid part.
    pub fn cell_area(&self, i: usize, j: usize) -> f32 {
        match self {
            Chart::Disc(m) => m.texel_area_in_disc(i, j),
            _ => {
                let (w, h, _) = self.grid_dims();
                1.0 / (w * h) as f32
            }
        }
    }

    /// Solid angle of cell (i, j) of `sheet` (exact for lat-long and cube; the disc's
    /// Jacobian at the valid part's centre times its area otherwise).
    pub fn cell_solid_angle(&self, sheet: usize, i: usize, j: usize) -> f32 {
        let (w, h, _) = self.grid_dims();
        let (s0, s1) = (i as f32 / w as f32, (i + 1) as f32 / w as f32);
        let (t0, t1) = (j as f32 / h as f32, (j + 1) as f32 / h as f32);
        match self {
            Chart::LatLong(_) => latlong::cell_solid_angle(s0, s1, t0, t1),
            Chart::Cube(_) => {
                let _ = sheet;
                cube::cell_solid_angle(s0, s1, t0, t1)
            }
            Chart::Disc(m) => {
                let area = m.texel_area_in_disc(i, j);
                if area <= 0.0 {
                    return 0.0;
                }
                let c = Vec2::new(0.5 * (s0 + s1), 0.5 * (t0 + t1));
                let xy = m.st_to_xy(c);
                let xy = if xy.length() > 1.0 {
                    xy.normalize() * 0.999
                } else {
                    xy
                };
                m.jacobian(m.xy_to_st(xy)) * area
            }
        }
    }

    /// Luminance representing cell (i, j) of `sheet` for importance sampling: the texel's
    /// own where cells are texels; the largest filtered value over the cell elsewhere.
    pub fn cell_luminance(&self, sheet: usize, i: usize, j: usize) -> f32 {
        let (w, h, _) = self.grid_dims();
        let probe = |f: &dyn Fn(Vec2) -> Vec3| {
            let mut m = 0.0f32;
            for (a, b) in [
                (0.5, 0.5),
                (0.02, 0.02),
                (0.98, 0.02),
                (0.02, 0.98),
                (0.98, 0.98),
            ] {
                let st = Vec2::new((i as f32 + a) / w as f32, (j as f32 + b) / h as f32);
                m = m.max(luminance(f(st)));
            }
            m
        };
        match self {
            Chart::LatLong(m) => match m.placement {
                Placement::Centred => luminance(m.grid.at(i, j)),
                Placement::Endpoints => probe(&|st| m.lookup_uv(st)),
            },
            Chart::Cube(m) => match m.placement {
                Placement::Centred => luminance(m.faces[sheet].at(i, j)),
                Placement::Endpoints => probe(&|st| m.lookup_face(sheet, st)),
            },
            Chart::Disc(m) => {
                if m.texel_area_in_disc(i, j) <= 0.0 {
                    0.0
                } else {
                    let c = Vec2::new((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
                    let xy = m.st_to_xy(c);
                    if xy.length() <= 1.0 {
                        luminance(m.grid.at(i, j))
                    } else {
                        luminance(m.lookup_xy(xy.normalize()))
                    }
                }
            }
        }
    }

    /// The radiance representing cell (i, j) of `sheet`: its texel where cells are texels,
    /// the filtered value at the cell centre elsewhere.
    pub fn cell_rgb(&self, sheet: usize, i: usize, j: usize) -> Vec3 {
        let (w, h, _) = self.grid_dims();
        let c = Vec2::new((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
        match self {
            Chart::LatLong(m) => match m.placement {
                Placement::Centred => m.grid.at(i, j),
                Placement::Endpoints => m.lookup_uv(c),
            },
            Chart::Cube(m) => match m.placement {
                Placement::Centred => m.faces[sheet].at(i, j),
                Placement::Endpoints => m.lookup_face(sheet, c),
            },
            Chart::Disc(m) => {
                let xy = m.st_to_xy(c);
                if xy.length() <= 1.0 {
                    m.grid.at(i, j)
                } else {
                    m.lookup_xy(xy.normalize())
                }
            }
        }
    }

    /// Luminance and solid angle of every cell of row `j` of `sheet` (the per-row form of
    /// [`Self::cell_luminance`] and [`Self::cell_solid_angle`], with fast paths where cells are
    /// texels: a lat-long row shares one solid angle). With `filtered`, texel cells report the
    /// mean of the bilinearly filtered map over the cell instead of the texel's own value
    /// (see [`crate::grid::cell_mean_luminance`]; discs: [`crate::disc::Disc::cell_filtered_luminance`]).
    pub fn row_terms(
        &self,
        sheet: usize,
        j: usize,
        filtered: bool,
        lum: &mut [f32],
        omega: &mut [f32],
    ) {
        let (w, h, _) = self.grid_dims();
        match self {
            Chart::LatLong(m) if m.placement == Placement::Centred => {
                let o = latlong::cell_solid_angle(
                    0.0,
                    1.0 / w as f32,
                    j as f32 / h as f32,
                    (j + 1) as f32 / h as f32,
                );
                if filtered {
                    m.row_mean_luminance(j, lum);
                } else {
                    let row = &m.grid.data[j * w..(j + 1) * w];
                    for i in 0..w {
                        lum[i] = luminance(row[i].truncate());
                    }
                }
                omega[..w].fill(o);
            }
            Chart::Cube(m) if m.placement == Placement::Centred => {
                let (t0, t1) = (j as f32 / h as f32, (j + 1) as f32 / h as f32);
                for i in 0..w {
                    lum[i] = if filtered {
                        m.cell_mean_luminance(sheet, i, j)
                    } else {
                        luminance(m.faces[sheet].at(i, j))
                    };
                    omega[i] = cube::cell_solid_angle(
                        i as f32 / w as f32,
                        (i + 1) as f32 / w as f32,
                        t0,
                        t1,
                    );
                }
            }
            _ => {
                for i in 0..w {
                    omega[i] = self.cell_solid_angle(sheet, i, j);
                    lum[i] = match self {
                        _ if omega[i] <= 0.0 => 0.0,
                        Chart::Disc(m) if filtered => m.cell_filtered_luminance(i, j),
                        // Only OpenEXR-placed maps get here (centred ones took the arms above).
                        Chart::LatLong(m) if filtered => m.cell_support_luminance(i, j),
                        Chart::Cube(m) if filtered => m.cell_support_luminance(sheet, i, j),
                        _ => self.cell_luminance(sheet, i, j),
                    };
                }
            }
        }
    }
}
