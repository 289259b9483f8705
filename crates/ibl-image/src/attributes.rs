//! Header attributes: named values a file carries beside its pixels (an EXR header attribute,
//! a Radiance header variable), such as the samples a render reached (`ibl:spp`) or the kind of
//! environment map a file holds (`ibl:kind`).
//!
//! EXR stores them as typed header attributes; Radiance `.hdr` as `name=value` lines of its
//! text header (the format's own way of carrying variables, which other readers skip). PFM and
//! PNG carry none: [`crate::write`] leaves them out of those files.

use anyhow::{Result, bail};

/// One attribute's value.
#[derive(Clone, Debug, PartialEq)]
pub enum AttrValue {
    /// A 32-bit integer (EXR `int`).
    Int(i32),
    /// A 32-bit float (EXR `float`).
    Float(f32),
    /// Text (EXR `string`).
    Text(String),
}

/// Named header attributes, kept sorted by name (names are unique), so that two sets with the
/// same contents compare equal whatever order a file stored them in.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Attributes(Vec<(String, AttrValue)>);

/// The longest attribute name accepted (EXR's own limit is 255 bytes).
pub const MAX_NAME_LEN: usize = 255;

impl Attributes {
    /// No attributes.
    pub fn new() -> Attributes {
        Attributes::default()
    }

    /// Sets `name` to `value`, replacing an earlier value of the same name. Names must be
    /// non-empty printable ASCII without `=` or whitespace, at most [`MAX_NAME_LEN`] bytes, and
    /// text values must be one line, so that every format that carries attributes can hold
    /// them unchanged.
    pub fn set(&mut self, name: &str, value: AttrValue) -> Result<()> {
        let printable = |c: char| c.is_ascii_graphic() && c != '=';
        if name.is_empty() || name.len() > MAX_NAME_LEN || !name.chars().all(printable) {
            bail!("bad attribute name {name:?} (printable ASCII without `=`, 1-255 bytes)");
        }
        if let AttrValue::Text(t) = &value
            && (t.contains(['\n', '\r', '\0']) || t.len() > 4096)
        {
            bail!("attribute {name}: text values must be one line of at most 4096 bytes");
        }
        match self.0.binary_search_by(|(n, _)| n.as_str().cmp(name)) {
            Ok(i) => self.0[i].1 = value,
            Err(i) => self.0.insert(i, (name.to_string(), value)),
        }
        Ok(())
    }

    /// The value of `name`, if present.
    pub fn get(&self, name: &str) -> Option<&AttrValue> {
        let i = self
            .0
            .binary_search_by(|(n, _)| n.as_str().cmp(name))
            .ok()?;
        Some(&self.0[i].1)
    }

    /// The integer value of `name`, if present and an integer.
    pub fn int(&self, name: &str) -> Option<i32> {
        match self.get(name)? {
            AttrValue::Int(i) => Some(*i),
            _ => None,
        }
    }

    /// The text value of `name`, if present and text.
    pub fn text(&self, name: &str) -> Option<&str> {
        match self.get(name)? {
            AttrValue::Text(t) => Some(t),
            _ => None,
        }
    }

    /// All attributes, sorted by name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &AttrValue)> {
        self.0.iter().map(|(n, v)| (n.as_str(), v))
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// Radiance header lines (`name=value`) for the attributes. Values are tagged by type so
/// they read back as written: `i:` integer, `f:` float (shortest round-trip form), `s:` text.
pub(crate) fn to_radiance_lines(attrs: &Attributes) -> String {
    let mut out = String::new();
    for (name, value) in attrs.iter() {
        let v = match value {
            AttrValue::Int(i) => format!("i:{i}"),
            AttrValue::Float(f) => format!("f:{f:?}"),
            AttrValue::Text(t) => format!("s:{t}"),
        };
        out.push_str(&format!("{name}={v}\n"));
    }
    out
}

/// Parses one Radiance header line written by [`to_radiance_lines`]; `None` for every other
/// line (Radiance's own variables, comments), which readers must skip.
pub(crate) fn from_radiance_line(line: &str) -> Option<(String, AttrValue)> {
    let (name, value) = line.split_once('=')?;
    let value = match value.split_at_checked(2)? {
        ("i:", v) => AttrValue::Int(v.parse().ok()?),
        ("f:", v) => AttrValue::Float(v.parse().ok()?),
        ("s:", v) => AttrValue::Text(v.to_string()),
        _ => return None,
    };
    Some((name.to_string(), value))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_values_that_a_format_could_not_hold_are_refused() {
        let mut a = Attributes::new();
        assert!(a.set("", AttrValue::Int(1)).is_err());
        assert!(a.set("a=b", AttrValue::Int(1)).is_err());
        assert!(a.set("a b", AttrValue::Int(1)).is_err());
        assert!(a.set("ok", AttrValue::Text("two\nlines".into())).is_err());
        a.set("ibl:spp", AttrValue::Int(3)).unwrap();
        a.set("ibl:spp", AttrValue::Int(4)).unwrap();
        assert_eq!(a.int("ibl:spp"), Some(4));
        assert_eq!(a.iter().count(), 1);
    }

    #[test]
    fn radiance_lines_round_trip_every_type() {
        let mut a = Attributes::new();
        a.set("ibl:spp", AttrValue::Int(-7)).unwrap();
        a.set("ibl:scale", AttrValue::Float(0.1)).unwrap();
        a.set("ibl:kind", AttrValue::Text("mirror_ball = x".into()))
            .unwrap();
        let mut back = Attributes::new();
        for line in to_radiance_lines(&a).lines() {
            let (n, v) = from_radiance_line(line).unwrap();
            back.set(&n, v).unwrap();
        }
        assert_eq!(back, a);
        assert_eq!(from_radiance_line("FORMAT=32-bit_rle_rgbe"), None);
        assert_eq!(from_radiance_line("EXPOSURE=1.0"), None);
    }
}
