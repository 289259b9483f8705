//! Six cube faces in six files, named by a face token: `px nx py ny pz nz` or
//! `posx negx posy negy posz negz` (any case), e.g. `sky_px.hdr` … `sky_nz.hdr`.

use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

const FAMILIES: [[&str; 6]; 2] = [
    ["posx", "negx", "posy", "negy", "posz", "negz"],
    ["px", "nx", "py", "ny", "pz", "nz"],
];

/// Where the face token sits in a file stem: (byte offset, family, face).
fn find_token(stem: &str) -> Option<(usize, usize, usize)> {
    let lower = stem.to_ascii_lowercase();
    let b = lower.as_bytes();
    for (fam, names) in FAMILIES.iter().enumerate() {
        for (face, name) in names.iter().enumerate() {
            // The last occurrence not glued to other letters ("px" must not match "pixel").
            for (at, _) in lower.rmatch_indices(name) {
                let before = at == 0 || !b[at - 1].is_ascii_alphabetic();
                let end = at + name.len();
                let after = end == b.len() || !b[end].is_ascii_alphabetic();
                if before && after {
                    return Some((at, fam, face));
                }
            }
        }
    }
    None
}

/// Whether a file name carries a face token.
pub fn has_face_token(path: &Path) -> bool {
    path.file_stem()
        .and_then(|s| s.to_str())
        .and_then(find_token)
        .is_some()
}

/// The six face files (+X … −Z) of the set that `path` belongs to.
pub fn face_paths(path: &Path) -> Result<[PathBuf; 6]> {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let Some((at, fam, face)) = find_token(stem) else {
        bail!(
            "{}: a face file must name its face (px nx py ny pz nz or posx … negz)",
            path.display()
        );
    };
    let token = &stem[at..at + FAMILIES[fam][face].len()];
    let upper = token.chars().all(|c| c.is_ascii_uppercase());
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    Ok(std::array::from_fn(|f| {
        let t = FAMILIES[fam][f];
        let t = if upper {
            t.to_ascii_uppercase()
        } else {
            t.to_string()
        };
        path.with_file_name(format!(
            "{}{}{}{}",
            &stem[..at],
            t,
            &stem[at + token.len()..],
            ext
        ))
    }))
}

/// Output names `NAME_px.EXT` … `NAME_nz.EXT` for `NAME.EXT`.
pub fn output_paths(path: &Path) -> [PathBuf; 6] {
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("env")
        .to_string();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    std::array::from_fn(|f| path.with_file_name(format!("{stem}_{}{ext}", FAMILIES[1][f])))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_sets_are_found_from_any_member() {
        let p = face_paths(Path::new("/a/sky_NY.hdr")).unwrap();
        assert_eq!(p[0], Path::new("/a/sky_PX.hdr"));
        assert_eq!(p[5], Path::new("/a/sky_NZ.hdr"));
        let p = face_paths(Path::new("posz.jpg")).unwrap();
        assert_eq!(p[1], Path::new("negx.jpg"));
        assert!(face_paths(Path::new("pixel.png")).is_err());
        assert!(!has_face_token(Path::new("expand.png")));
        assert_eq!(
            output_paths(Path::new("o/env.exr"))[3],
            Path::new("o/env_ny.exr")
        );
    }
}
