//! A line-by-line check of OBJ and MTL text before `tobj` parses it.
//!
//! `tobj` does the triangulation and the single-index rebuild well, but its errors carry no
//! line number ("face parse error") and it accepts non-finite numbers. This scan checks every
//! statement the importer relies on — numbers parse and are finite, face indices are non-zero
//! and refer to vertices that exist (negative ones relative to the vertices so far, positive
//! ones to the whole file, as OBJ allows forward references) — and reports `line: problem`.

use std::fmt;

/// A problem on one line (1-based).
#[derive(Debug, PartialEq)]
pub(crate) struct LineError {
    /// The line number.
    pub line: usize,
    /// What is wrong.
    pub msg: String,
}

impl fmt::Display for LineError {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{}: {}", self.line, self.msg)
    }
}

fn err<T>(line: usize, msg: impl Into<String>) -> Result<T, LineError> {
    Err(LineError {
        line,
        msg: msg.into(),
    })
}

/// What the scan found that the importer needs: the `mtllib` statements (line, file name).
#[derive(Debug, Default)]
pub(crate) struct ObjScan {
    /// Material libraries in file order, with the line that names each.
    pub mtllibs: Vec<(usize, String)>,
}

/// Finite numbers, `count` of them when `counts` is given, else any number in `counts`.
fn numbers(
    line: usize,
    what: &str,
    words: &[&str],
    counts: &[usize],
) -> Result<Vec<f32>, LineError> {
    if !counts.contains(&words.len()) {
        return err(
            line,
            format!("`{what}` takes {counts:?} numbers, not {}", words.len()),
        );
    }
    words
        .iter()
        .map(|w| match w.parse::<f32>() {
            Ok(x) if x.is_finite() => Ok(x),
            Ok(_) => err(line, format!("`{what}`: {w} is not a finite number")),
            Err(_) => err(line, format!("`{what}`: `{w}` is not a number")),
        })
        .collect()
}

/// A line's words up to a `#` comment (exporters write `Ka 0.63 0.06 0.05 # Red`).
fn statement(raw: &str) -> Vec<&str> {
    raw.split_whitespace()
        .take_while(|w| !w.starts_with('#'))
        .collect()
}

/// Vertex counts so far: positions, texture coordinates, normals.
const KINDS: [&str; 3] = ["vertex", "texture coordinate", "normal"];

/// Checks an OBJ file's text.
pub(crate) fn scan_obj(text: &str) -> Result<ObjScan, LineError> {
    let mut scan = ObjScan::default();
    let mut counts = [0usize; 3];
    // Positive indices may refer forward; they are checked against the totals at the end.
    let mut forward: Vec<(usize, usize, usize)> = Vec::new(); // (line, kind, index)
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let words = statement(raw);
        let Some((&key, args)) = words.split_first() else {
            continue;
        };
        match key {
            "v" => {
                let v = numbers(line, "v", args, &[3, 4, 6])?;
                if v.len() == 4 && v[3] == 0.0 {
                    return err(line, "`v` has a w of 0");
                }
                counts[0] += 1;
            }
            "vt" => {
                numbers(line, "vt", args, &[2, 3])?;
                counts[1] += 1;
            }
            "vn" => {
                numbers(line, "vn", args, &[3])?;
                counts[2] += 1;
            }
            "f" | "l" | "p" => {
                if args.is_empty() {
                    return err(line, format!("`{key}` has no vertices"));
                }
                for corner in args {
                    face_corner(line, corner, &counts, &mut forward)?;
                }
            }
            "mtllib" => {
                let name = raw.trim().strip_prefix("mtllib").unwrap_or("").trim();
                if name.is_empty() {
                    return err(line, "`mtllib` names no file");
                }
                scan.mtllibs.push((line, name.to_owned()));
            }
            _ => {}
        }
    }
    for (line, kind, i) in forward {
        if i > counts[kind] {
            return err(
                line,
                format!(
                    "{} {i} does not exist (the file has {})",
                    KINDS[kind], counts[kind]
                ),
            );
        }
    }
    Ok(scan)
}

/// One `v`, `v/vt`, `v//vn` or `v/vt/vn` corner.
fn face_corner(
    line: usize,
    corner: &str,
    counts: &[usize; 3],
    forward: &mut Vec<(usize, usize, usize)>,
) -> Result<(), LineError> {
    let parts: Vec<&str> = corner.split('/').collect();
    if parts.len() > 3 || parts[0].is_empty() {
        return err(line, format!("malformed face corner `{corner}`"));
    }
    for (kind, p) in parts.iter().enumerate() {
        if p.is_empty() && kind > 0 {
            continue;
        }
        let i: i64 = match p.parse() {
            Ok(i) => i,
            Err(_) => return err(line, format!("malformed face corner `{corner}`")),
        };
        match i {
            0 => {
                return err(
                    line,
                    format!("face corner `{corner}`: OBJ indices start at 1"),
                );
            }
            i if i < 0 => {
                if i.unsigned_abs() > counts[kind] as u64 {
                    return err(
                        line,
                        format!(
                            "face corner `{corner}`: {} {i} does not exist ({} so far)",
                            KINDS[kind], counts[kind]
                        ),
                    );
                }
            }
            i => forward.push((line, kind, usize::try_from(i).unwrap_or(usize::MAX))),
        }
    }
    Ok(())
}

/// Checks an MTL file's text: colours are three finite numbers, scalars one, `newmtl` and
/// map statements name something.
pub(crate) fn scan_mtl(text: &str) -> Result<(), LineError> {
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let words = statement(raw);
        let Some((&key, args)) = words.split_first() else {
            continue;
        };
        match key {
            "Ka" | "Kd" | "Ks" | "Ke" => {
                let c = numbers(line, key, args, &[3])?;
                if c.iter().any(|&x| x < 0.0) {
                    return err(line, format!("`{key}` has a negative component"));
                }
            }
            "Ns" | "Ni" | "d" => {
                numbers(line, key, args, &[1])?;
            }
            "illum" if args.len() != 1 || args[0].parse::<u8>().is_err() => {
                return err(line, "`illum` takes one integer from 0 to 255");
            }
            "newmtl" if args.is_empty() => return err(line, "`newmtl` names no material"),
            k if (k.starts_with("map_") || k == "bump") && args.is_empty() => {
                return err(line, format!("`{k}` names no file"));
            }
            _ => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_errors_name_their_line() {
        let ok = "mtllib a b.mtl\nv 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\nvt 0 0\nf -3/1 -2/1 -1/1\n";
        let scan = scan_obj(ok).unwrap();
        assert_eq!(scan.mtllibs, vec![(1, "a b.mtl".to_owned())]);
        let cases = [
            ("v 0 0\n", 1, "numbers"),
            ("v 0 0 0\nv 0 nan 0\n", 2, "finite"),
            ("v 0 0 0 0\n", 1, "w of 0"),
            ("v 0 0 0\nf 1 2 3\n", 2, "vertex 2 does not exist"),
            ("v 0 0 0\n\nf 1 -2 1\n", 3, "vertex -2"),
            ("v 0 0 0\nf 0 1 1\n", 2, "start at 1"),
            ("v 0 0 0\nf 1/9 1 1\n", 2, "texture coordinate 9"),
            ("v 0 0 0\nf 1/x 1 1\n", 2, "malformed"),
            ("v 0 0 0\nf 1 1 99999999999999999999999\n", 2, "malformed"),
            ("mtllib\n", 1, "names no file"),
        ];
        for (text, line, needle) in cases {
            let e = scan_obj(text).unwrap_err();
            assert_eq!(e.line, line, "{text:?}: {e}");
            assert!(e.msg.contains(needle), "{text:?}: {e}");
        }
    }

    #[test]
    fn mtl_errors_name_their_line() {
        assert!(scan_mtl("newmtl a\nKd 1 1 1\nmap_Kd -bm 1 t.png\nillum 2\n").is_ok());
        assert!(scan_mtl("  Ka 0.63 0.065 0.05 # Red\r\n# only a comment\n").is_ok());
        assert!(scan_obj("v 0 0 0 # origin\nf 1 1 1 # degenerate\n").is_ok());
        for (text, line) in [
            ("newmtl a\nKd 1 1\n", 2),
            ("newmtl a\n\nKs 1 inf 1\n", 3),
            ("Kd -1 0 0\n", 1),
            ("newmtl\n", 1),
            ("map_Kd\n", 1),
            ("illum 300\n", 1),
            ("Ns x\n", 1),
        ] {
            assert_eq!(scan_mtl(text).unwrap_err().line, line, "{text:?}");
        }
    }
}
