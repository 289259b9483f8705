//! The URIs a glTF file uses to refer to its buffers and images.
//!
//! glTF allows two kinds: `data:` URIs (the bytes inline, base64 or percent-encoded) and
//! relative references, resolved against the glTF file's directory after percent-decoding
//! (RFC 3986, as the glTF spec says). Everything else — absolute paths, other schemes such as
//! `file:` or `http:` — is refused, so that a model can only read files beside it (or below
//! or above it through `..`, which the spec allows; errors always name the resolved path).

use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// Where a URI's bytes come from.
#[derive(Debug, PartialEq)]
pub(crate) enum UriSource {
    /// The bytes of a `data:` URI, decoded.
    Data(Vec<u8>),
    /// A file, resolved against the referring file's directory.
    File(PathBuf),
}

/// Resolves `uri` found in a file in directory `dir`.
pub(crate) fn resolve(uri: &str, dir: &Path) -> Result<UriSource> {
    if let Some(rest) = uri.strip_prefix("data:") {
        return decode_data(rest).map(UriSource::Data);
    }
    if let Some(scheme) = scheme(uri) {
        bail!("URI scheme `{scheme}:` is not supported (only data: URIs and relative paths)");
    }
    let path = percent_decode(uri)?;
    if path.is_empty() {
        bail!("the URI is empty");
    }
    if path.contains('\0') {
        bail!("the URI contains a NUL character");
    }
    if path.starts_with('/') || path.starts_with('\\') || Path::new(&path).has_root() {
        bail!("absolute paths are not allowed (URIs are relative to the glTF file)");
    }
    if let Some(q) = path.find(['?', '#']) {
        bail!(
            "the URI has a query or fragment (`{}`), which a file cannot have",
            &path[q..]
        );
    }
    Ok(UriSource::File(dir.join(path)))
}

/// The scheme of an absolute URI (`ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ) ":"`), if any.
/// A Windows drive letter (`C:`) counts too: it is not a relative reference either.
fn scheme(uri: &str) -> Option<&str> {
    let colon = uri.find(':')?;
    let s = &uri[..colon];
    let mut chars = s.chars();
    let first = chars.next()?;
    (first.is_ascii_alphabetic()
        && chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.')))
    .then_some(s)
}

/// `[<mediatype>][;base64],<data>` → the bytes.
fn decode_data(rest: &str) -> Result<Vec<u8>> {
    let Some((meta, data)) = rest.split_once(',') else {
        bail!("malformed data: URI (no `,` before the data)");
    };
    if meta.split(';').any(|p| p.eq_ignore_ascii_case("base64")) {
        base64_decode(data)
    } else {
        Ok(percent_decode_bytes(data)?)
    }
}

/// Standard base64 (RFC 4648 §4), padding optional; whitespace is not allowed in URIs.
fn base64_decode(s: &str) -> Result<Vec<u8>> {
    let s = s.trim_end_matches('=');
    let mut out = Vec::with_capacity(s.len() / 4 * 3 + 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    for (i, c) in s.bytes().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => bail!("malformed base64 in data: URI (byte {i} of the data)"),
        };
        acc = (acc << 6) | v as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    if bits >= 6 {
        bail!("malformed base64 in data: URI (a dangling character at the end)");
    }
    Ok(out)
}

/// RFC 3986 percent-decoding to UTF-8 text.
fn percent_decode(s: &str) -> Result<String> {
    String::from_utf8(percent_decode_bytes(s)?)
        .map_err(|_| anyhow::anyhow!("the percent-decoded URI is not UTF-8"))
}

fn percent_decode_bytes(s: &str) -> Result<Vec<u8>> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok());
            match hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                Some(v) => out.push(v),
                None => bail!("malformed percent-encoding at byte {i} of the URI"),
            }
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_rfc4648_vectors() {
        for (plain, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64_decode(enc).unwrap(), plain.as_bytes(), "{enc}");
            assert_eq!(
                base64_decode(enc.trim_end_matches('=')).unwrap(),
                plain.as_bytes()
            );
        }
        assert_eq!(base64_decode("//8=").unwrap(), [0xff, 0xff]);
        assert!(base64_decode("Zm9v!").is_err());
        assert!(base64_decode("Z").is_err());
    }

    #[test]
    fn resolves_relative_and_refuses_the_rest() {
        let dir = Path::new("/models/duck");
        assert_eq!(
            resolve("Duck%200.bin", dir).unwrap(),
            UriSource::File(dir.join("Duck 0.bin"))
        );
        assert_eq!(
            resolve("../tex/a.png", dir).unwrap(),
            UriSource::File(dir.join("../tex/a.png"))
        );
        assert_eq!(
            resolve("data:application/octet-stream;base64,AAEC", dir).unwrap(),
            UriSource::Data(vec![0, 1, 2])
        );
        assert_eq!(
            resolve("data:,a%20b", dir).unwrap(),
            UriSource::Data(b"a b".to_vec())
        );
        for bad in [
            "/etc/passwd",
            "%2Fetc/passwd",
            "file:///etc/passwd",
            "http://example.com/a.bin",
            "C:/x.bin",
            "",
            "a%zz.bin",
            "a.bin?x=1",
            "data:base64",
        ] {
            assert!(resolve(bad, dir).is_err(), "{bad} must be refused");
        }
    }
}
