//! Tidy tests, in the manner of rust-analyzer's: plain Rust that walks the repository's files and
//! fails, naming file:line, where the code or the docs break a rule ARCHITECTURE.md states.
//!
//! Each rule is a function over (path, text) returning its violations, so that each test also
//! runs its rule on a small inline sample that breaks it and asserts that the rule notices.
//!
//! - `library_crates_do_not_print`: no `println!`/`eprintln!`/`print!`/`eprint!`/`dbg!` in
//!   the non-test source of `crates/` (libraries return values; tools print).
//! - `files_are_written_atomically`: no `std::fs::write`, `File::create`, or `OpenOptions` /
//!   `File::options` opened for writing in the non-test source of `crates/`, `tools/` and
//!   `xtask/src`: every file goes through `ibl_atomic`.
//! - `unsafe_has_a_safety_comment`: every `unsafe` block, `unsafe fn` and `unsafe impl` has a
//!   `// SAFETY:` comment (for an `unsafe fn`, a `# Safety` doc section also counts) in the
//!   comments and attributes right above its line.
//! - `docs_name_no_path_outside_the_repository`: the Markdown docs and doc comments name no
//!   absolute path (but the OS's `/proc`, `/sys`, `/dev`), home-relative path or `../` path
//!   leaving the repository, except the documented asset location `../shared/assets`
//!   (relative to the repository root; Markdown links resolve from their file's folder).
//! - `generated_scene_assets_are_current`: the files under `scenes/` that `cargo xtask
//!   gen-scenes` writes are byte for byte what its generator (`ibl-assets`) makes now.
//!
//! Test code (`tests/` folders, `examples/`, `#[cfg(test)]` items) is exempt from the first two.

use std::path::{Path, PathBuf};

/// One broken rule: "path:line: what".
type Violations = Vec<String>;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Every file under `dir` (recursively) whose name ends with `ext`, skipping build output and
/// hidden folders, sorted.
fn files(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name.starts_with('.') || name == "target" {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else if name.ends_with(ext) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The repository's Rust sources under the given top-level folders, with their text.
fn sources(dirs: &[&str]) -> Vec<(PathBuf, String)> {
    let root = repo_root();
    let mut out = Vec::new();
    for d in dirs {
        for p in files(&root.join(d), ".rs") {
            let text = std::fs::read_to_string(&p).unwrap();
            out.push((p.strip_prefix(&root).unwrap().to_path_buf(), text));
        }
    }
    out
}

/// Runs `rule` over every file and fails with all the violations found.
fn check_all(files: &[(PathBuf, String)], rule: fn(&Path, &str) -> Violations) {
    assert!(!files.is_empty(), "no files to check");
    let v: Violations = files.iter().flat_map(|(p, t)| rule(p, t)).collect();
    assert!(v.is_empty(), "{} violation(s):\n{}", v.len(), v.join("\n"));
}

// ---------------------------------------------------------------------------------------------
// A small Rust lexer: enough to tell code from comments and string literals.

/// `text` with every comment and the contents of every string and char literal replaced by
/// spaces (newlines kept), so that a search in the result finds only code, at the same offsets.
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = b.to_vec();
    let mut i = 0;
    while i < b.len() {
        let end = match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => line_end(b, i),
            b'/' if b.get(i + 1) == Some(&b'*') => block_comment_end(b, i),
            b'"' => string_end(b, i + 1),
            b'r' | b'b' if !ident_before(b, i) => match raw_string_start(b, i) {
                Some((open, hashes)) => raw_string_end(b, open, hashes),
                None => {
                    i += 1;
                    continue;
                }
            },
            b'\'' => char_end(text, i).unwrap_or(i + 1),
            _ => {
                i += 1;
                continue;
            }
        };
        blank(&mut out, i, end);
        i = end;
    }
    String::from_utf8(out).unwrap()
}

fn ident_before(b: &[u8], i: usize) -> bool {
    i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')
}

fn blank(out: &mut [u8], from: usize, to: usize) {
    for c in &mut out[from..to] {
        if *c != b'\n' {
            *c = b' ';
        }
    }
}

fn line_end(b: &[u8], i: usize) -> usize {
    b[i..]
        .iter()
        .position(|&c| c == b'\n')
        .map_or(b.len(), |n| i + n)
}

/// The end of a (nested) block comment starting at `i`.
fn block_comment_end(b: &[u8], mut i: usize) -> usize {
    let mut depth = 0;
    while i < b.len() {
        if b[i..].starts_with(b"/*") {
            depth += 1;
            i += 2;
        } else if b[i..].starts_with(b"*/") {
            depth -= 1;
            i += 2;
            if depth == 0 {
                return i;
            }
        } else {
            i += 1;
        }
    }
    b.len()
}

/// The end of a string whose contents start at `i` (just after the quote).
fn string_end(b: &[u8], mut i: usize) -> usize {
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'"' => return i + 1,
            _ => i += 1,
        }
    }
    b.len()
}

/// `r"`, `r#"`, `br"`, `b"`: the index of the opening quote and the number of hashes.
fn raw_string_start(b: &[u8], i: usize) -> Option<(usize, Option<usize>)> {
    let j = if b[i] == b'b' && b.get(i + 1) == Some(&b'r') {
        i + 2
    } else if b[i] == b'b' {
        return (b.get(i + 1) == Some(&b'"')).then_some((i + 1, None));
    } else {
        i + 1
    };
    let hashes = b[j..].iter().take_while(|&&c| c == b'#').count();
    (b.get(j + hashes) == Some(&b'"')).then_some((j + hashes, Some(hashes)))
}

fn raw_string_end(b: &[u8], open: usize, hashes: Option<usize>) -> usize {
    let Some(h) = hashes else {
        return string_end(b, open + 1);
    };
    let mut close = vec![b'"'];
    close.extend(std::iter::repeat_n(b'#', h));
    (open + 1..b.len())
        .find(|&k| b[k..].starts_with(&close))
        .map_or(b.len(), |k| k + close.len())
}

/// A char literal at `i` (`'x'`, `'\n'`, `'\u{..}'`, multi-byte chars) rather than a lifetime.
fn char_end(text: &str, i: usize) -> Option<usize> {
    let b = text.as_bytes();
    if b.get(i + 1) == Some(&b'\\') {
        return (i + 2..b.len().min(i + 12))
            .find(|&k| b[k] == b'\'')
            .map(|k| k + 1);
    }
    let len = text.get(i + 1..)?.chars().next()?.len_utf8();
    (b.get(i + 1 + len) == Some(&b'\'')).then_some(i + 2 + len)
}

/// Line ranges (0-based, inclusive) of the items marked `#[cfg(test)]`, found in `code` (the
/// output of [`code_only`], whose braces are all real).
fn test_regions(code: &str) -> Vec<(usize, usize)> {
    let b = code.as_bytes();
    let mut regions = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find("#[cfg(test)]") {
        let start = from + k;
        let end = item_end(b, start + "#[cfg(test)]".len());
        regions.push((line_of(code, start), line_of(code, end.saturating_sub(1))));
        from = end.max(start + 1);
    }
    regions
}

/// The end of the item starting at `i`: its matching `}`, or its `;` if it has no body.
fn item_end(b: &[u8], mut i: usize) -> usize {
    let mut depth = 0usize;
    while i < b.len() {
        match b[i] {
            b'{' => depth += 1,
            b'}' if depth <= 1 => return i + 1,
            b'}' => depth -= 1,
            b';' if depth == 0 => return i + 1,
            _ => {}
        }
        i += 1;
    }
    b.len()
}

fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset]
        .iter()
        .filter(|&&c| c == b'\n')
        .count()
}

/// Is `path` test code as a whole (an integration test, an example, the ibl-tests package)?
fn is_test_file(path: &Path) -> bool {
    let s = path.to_string_lossy().replace('\\', "/");
    s.starts_with("tests/")
        || ["/tests/", "/examples/", "/benches/"]
            .iter()
            .any(|d| s.contains(d))
}

/// The non-test code lines of a source file: (1-based line number, code without comments and
/// literals). Empty for test files.
fn non_test_code(path: &Path, text: &str) -> Vec<(usize, String)> {
    if is_test_file(path) {
        return Vec::new();
    }
    let code = code_only(text);
    let tests = test_regions(&code);
    code.lines()
        .enumerate()
        .filter(|(n, _)| !tests.iter().any(|&(a, b)| (a..=b).contains(n)))
        .map(|(n, l)| (n + 1, l.to_string()))
        .collect()
}

/// Does `line` contain `word` as a whole identifier (not part of a longer one)?
fn find_word(line: &str, word: &str) -> Option<usize> {
    let b = line.as_bytes();
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    line.match_indices(word)
        .map(|(k, _)| k)
        .find(|&k| (k == 0 || !ident(b[k - 1])) && b.get(k + word.len()).is_none_or(|&c| !ident(c)))
}

// ---------------------------------------------------------------------------------------------
// Rule 1: libraries do not print.

const PRINTS: [&str; 5] = ["println", "eprintln", "print", "eprint", "dbg"];

fn prints_in_library(path: &Path, text: &str) -> Violations {
    let mut v = Vec::new();
    for (n, line) in non_test_code(path, text) {
        for m in PRINTS {
            if let Some(k) = find_word(&line, m)
                && line[k + m.len()..].trim_start().starts_with('!')
            {
                v.push(format!(
                    "{}:{n}: `{m}!` in a library: return the message (a value or an error) and let the tool print it",
                    path.display()
                ));
            }
        }
    }
    v
}

#[test]
fn library_crates_do_not_print() {
    let sample = "fn f() {\n    println!(\"x\");\n}\n/// `eprintln!` in a doc is fine\n\
                  #[cfg(test)]\nmod tests {\n    fn g() { eprintln!(\"a notice {{\"); }\n}\n";
    let v = prints_in_library(Path::new("crates/x/src/lib.rs"), sample);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(
        v[0].starts_with("crates/x/src/lib.rs:2: `println!`"),
        "{v:?}"
    );
    assert!(
        prints_in_library(Path::new("crates/x/src/a.rs"), "fn f() { dbg!(1); }")[0]
            .contains("dbg!")
    );
    assert!(prints_in_library(Path::new("crates/x/tests/t.rs"), sample).is_empty());
    check_all(&sources(&["crates"]), prints_in_library);
}

// ---------------------------------------------------------------------------------------------
// Rule 2: files are written through the atomic writer.

fn direct_writes(path: &Path, text: &str) -> Violations {
    let lines = non_test_code(path, text);
    let mut v = Vec::new();
    for (i, (n, line)) in lines.iter().enumerate() {
        let what = if find_word(line, "fs::write").is_some() {
            Some("std::fs::write")
        } else if line.contains("File::create") {
            Some("File::create")
        } else if line.contains("OpenOptions") || line.contains("File::options") {
            opens_for_writing(&lines[i..]).then_some("OpenOptions for writing")
        } else {
            None
        };
        if let Some(what) = what {
            v.push(format!(
                "{}:{n}: `{what}`: write files through ibl_atomic (a temporary file renamed into place)",
                path.display()
            ));
        }
    }
    v
}

/// Does the statement starting on the first of `lines` ask for write access?
fn opens_for_writing(lines: &[(usize, String)]) -> bool {
    let mut stmt = String::new();
    for (_, l) in lines {
        stmt.push_str(l);
        if l.contains(';') {
            break;
        }
    }
    let stmt: String = stmt.split_whitespace().collect();
    [
        ".write(true)",
        ".append(true)",
        ".create(true)",
        ".create_new(true)",
        ".truncate(true)",
    ]
    .iter()
    .any(|w| stmt.contains(w))
}

#[test]
fn files_are_written_atomically() {
    let sample = "fn f(p: &Path) -> Result<()> {\n    std::fs::write(p, b\"x\")?;\n    \
                  let r = OpenOptions::new().read(true).open(p)?;\n    let w = OpenOptions::new()\n        \
                  .append(true)\n        .open(p)?;\n    let s = \"File::create\";\n    Ok(())\n}\n\
                  #[cfg(test)]\nmod tests {\n    fn g() { std::fs::write(\"fixture\", \"}\").unwrap(); }\n}\n";
    let v = direct_writes(Path::new("xtask/src/a.rs"), sample);
    assert_eq!(v.len(), 2, "{v:?}");
    assert!(
        v[0].starts_with("xtask/src/a.rs:2: `std::fs::write`"),
        "{v:?}"
    );
    assert!(
        v[1].starts_with("xtask/src/a.rs:4: `OpenOptions for writing`"),
        "{v:?}"
    );
    let create = direct_writes(
        Path::new("tools/t/src/main.rs"),
        "let f = File::create(p)?;",
    );
    assert_eq!(create.len(), 1, "{create:?}");
    check_all(&sources(&["crates", "tools", "xtask/src"]), direct_writes);
}

// ---------------------------------------------------------------------------------------------
// Rule 3: `unsafe` says why it is sound.

fn unsafe_without_safety(path: &Path, text: &str) -> Violations {
    let code = code_only(text);
    let src: Vec<&str> = text.lines().collect();
    let mut v = Vec::new();
    for (n, line) in code.lines().enumerate() {
        let Some(k) = find_word(line, "unsafe") else {
            continue;
        };
        let rest = line[k + "unsafe".len()..].trim_start();
        let is_fn = rest.starts_with("fn") || rest.starts_with("extern");
        if !(is_fn || rest.starts_with('{') || rest.starts_with("impl") || rest.is_empty()) {
            continue;
        }
        if !justified(&src, n, is_fn) {
            v.push(format!(
                "{}:{}: `unsafe` without a `// SAFETY:` comment right above it saying why it is sound",
                path.display(),
                n + 1
            ));
        }
    }
    v
}

/// Do the comment and attribute lines right above line `n` (or line `n` itself, before the
/// `unsafe`) hold a `SAFETY:` comment (or, for an `unsafe fn`, a `# Safety` doc section)?
fn justified(src: &[&str], n: usize, is_fn: bool) -> bool {
    let ok =
        |l: &str| l.contains("SAFETY:") || (is_fn && l.trim_start().starts_with("/// # Safety"));
    if src[n].split("unsafe").next().is_some_and(ok) {
        return true;
    }
    src[..n]
        .iter()
        .rev()
        .map(|l| l.trim_start())
        .take_while(|l| l.starts_with("//") || l.starts_with("#[") || l.starts_with("#!["))
        .any(ok)
}

#[test]
fn unsafe_has_a_safety_comment() {
    let sample = "fn f(v: &[u32]) -> u32 {\n    // SAFETY: v is not empty (checked by the caller).\n    \
                  let a = unsafe { *v.get_unchecked(0) };\n    let b = unsafe { *v.get_unchecked(1) };\n    \
                  a + b\n}\n/// Does it.\n///\n/// # Safety\n/// The CPU has AVX2.\n#[target_feature(enable = \"avx2\")]\n\
                  unsafe fn g() {}\n/// Not a safety note.\nunsafe fn h() {}\n// The word unsafe in a comment.\n\
                  struct S;\nunsafe impl Send for S {}\n";
    let v = unsafe_without_safety(Path::new("crates/x/src/k.rs"), sample);
    let lines: Vec<&str> = v.iter().map(|m| m.split(": ").next().unwrap()).collect();
    assert_eq!(
        lines,
        [
            "crates/x/src/k.rs:4",
            "crates/x/src/k.rs:14",
            "crates/x/src/k.rs:17"
        ],
        "{v:?}"
    );
    check_all(
        &sources(&["crates", "tools", "xtask", "tests"]),
        unsafe_without_safety,
    );
}

// ---------------------------------------------------------------------------------------------
// Rule 4: docs name only paths inside the repository (and the documented asset location).

/// The one place outside the repository docs may name: the real-world assets beside the
/// checkout (README.md, "Set-up"), written relative to the repository root.
const ASSET_LOCATION: &str = "../shared/assets";

/// Absolute paths that are the operating system's own interfaces, the same on every machine
/// (`/proc/cpuinfo`), not places on this one.
const OS_INTERFACES: [&str; 3] = ["/proc/", "/sys/", "/dev/"];

/// The documentation text of a file: all of a Markdown file, the doc comments of a Rust file,
/// as (1-based line, text).
fn doc_lines(path: &Path, text: &str) -> Vec<(usize, String)> {
    let rust = path.extension().is_some_and(|e| e == "rs");
    text.lines()
        .enumerate()
        .filter_map(|(n, l)| {
            let t = l.trim_start();
            let doc = t.strip_prefix("///").or_else(|| t.strip_prefix("//!"));
            match (rust, doc) {
                (false, _) => Some((n + 1, l.to_string())),
                (true, Some(d)) => Some((n + 1, d.to_string())),
                (true, None) => None,
            }
        })
        .collect()
}

/// The path-like words of a line: each starting `/x`, `~/` or `../` after a space, quote,
/// bracket or the line's start, up to the next space, quote or bracket; Markdown link targets
/// are marked (they resolve against the file's folder).
fn path_words(line: &str) -> Vec<(String, bool)> {
    let b = line.as_bytes();
    let stop = |c: u8| c.is_ascii_whitespace() || b"`'\"()[]<>,;*|".contains(&c);
    let mut out = Vec::new();
    for k in 0..b.len() {
        let starts = b[k..].starts_with(b"../")
            || b[k..].starts_with(b"~/")
            || (b[k] == b'/' && b.get(k + 1).is_some_and(|c| c.is_ascii_alphabetic()));
        let after_stop = k == 0 || stop(b[k - 1]);
        if starts && after_stop {
            let end = (k..b.len()).find(|&j| stop(b[j])).unwrap_or(b.len());
            let link = k >= 2 && &b[k - 2..k] == b"](";
            out.push((line[k..end].to_string(), link));
        }
    }
    out
}

/// Does the relative `word` (from `base`, a folder inside the repository given relative to its
/// root) leave the repository?
fn escapes(base: &Path, word: &str) -> bool {
    let mut depth = base.components().count() as i64;
    for part in word.split('/') {
        match part {
            ".." => depth -= 1,
            "" | "." => {}
            _ => depth += 1,
        }
        if depth < 0 {
            return true;
        }
    }
    false
}

fn paths_outside(path: &Path, text: &str) -> Violations {
    let mut v = Vec::new();
    let folder = path.parent().unwrap_or(Path::new(""));
    for (n, line) in doc_lines(path, text) {
        for (word, link) in path_words(&line) {
            let bare_prefix = word == "../" || word == "~/";
            let outside = if bare_prefix {
                false
            } else if word.starts_with('/') {
                word.matches('/').count() >= 2 && !OS_INTERFACES.iter().any(|p| word.starts_with(p))
            } else if word.starts_with('~') {
                true
            } else if link {
                escapes(folder, &word)
            } else {
                !word.starts_with(ASSET_LOCATION) && escapes(Path::new(""), &word)
            };
            if outside {
                v.push(format!(
                    "{}:{n}: `{word}` is outside the repository (name repository paths from its root; the only outside place is `{ASSET_LOCATION}`)",
                    path.display()
                ));
            }
        }
    }
    v
}

#[test]
fn docs_name_no_path_outside_the_repository() {
    let md = "See [the map](../ARCHITECTURE.md), `crates/ibl-core` and `../shared/assets/probes`.\n\
              Models live in /work/shared/assets/models.\nOr ~/assets, or `../../elsewhere/x.exr`.\n\
              And [out](../../x.md); samples/s and https://example.com/a/b are not paths.\n";
    let v = paths_outside(Path::new("docs/a.md"), md);
    let lines: Vec<&str> = v.iter().map(|m| m.split(": ").next().unwrap()).collect();
    assert_eq!(
        lines,
        ["docs/a.md:2", "docs/a.md:3", "docs/a.md:3", "docs/a.md:4"],
        "{v:?}"
    );
    let rs = "//! Reads `/tmp/x/y.exr`, not `/proc/cpuinfo`.\nfn f() { let p = \"/tmp/x/y\"; }\n";
    assert_eq!(paths_outside(Path::new("crates/x/src/lib.rs"), rs).len(), 1);
    let root = repo_root();
    let mut docs: Vec<(PathBuf, String)> = files(&root, ".md")
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p.strip_prefix(&root).unwrap().to_path_buf(), text)
        })
        .collect();
    docs.extend(sources(&["crates", "tools", "xtask", "tests"]));
    check_all(&docs, paths_outside);
}

// ---------------------------------------------------------------------------------------------
// Rule 5: the generated assets in scenes/ are what the generator makes.

/// Compares a generated file with the shipped one (None: missing).
fn shipped_differs(name: &str, generated: &[u8], shipped: Option<&[u8]>) -> Option<String> {
    let msg = match shipped {
        None => "is missing".to_string(),
        Some(s) if s == generated => return None,
        Some(s) => match s.iter().zip(generated).position(|(a, b)| a != b) {
            Some(k) => format!("differs from the generator's output at byte {k}"),
            None => format!(
                "is {} bytes, the generator makes {}",
                s.len(),
                generated.len()
            ),
        },
    };
    Some(format!(
        "scenes/{name}:1: {msg}: run `cargo xtask gen-scenes` and commit the result"
    ))
}

#[test]
fn generated_scene_assets_are_current() {
    assert!(shipped_differs("a", b"abc", Some(b"abc")).is_none());
    assert!(
        shipped_differs("a", b"abc", Some(b"abd"))
            .unwrap()
            .contains("at byte 2")
    );
    assert!(
        shipped_differs("a", b"abc", Some(b"ab"))
            .unwrap()
            .contains("is 2 bytes")
    );
    assert!(
        shipped_differs("a", b"abc", None)
            .unwrap()
            .contains("missing")
    );

    let tmp = tempfile::tempdir().unwrap();
    ibl_assets::write_all(tmp.path()).unwrap();
    let scenes = repo_root().join("scenes");
    let mut v = Vec::new();
    for name in ibl_assets::GENERATED {
        let generated = std::fs::read(tmp.path().join(name)).unwrap();
        let shipped = std::fs::read(scenes.join(name)).ok();
        v.extend(shipped_differs(name, &generated, shipped.as_deref()));
    }
    // Nothing else in the generated folders: every byte there has a known origin.
    for d in ibl_assets::GENERATED_FOLDERS {
        for p in files(&scenes.join(d), "") {
            let rel = p
                .strip_prefix(&scenes)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            if !ibl_assets::GENERATED.contains(&rel.as_str()) {
                v.push(format!(
                    "scenes/{rel}:1: not made by `cargo xtask gen-scenes`"
                ));
            }
        }
    }
    assert!(v.is_empty(), "{}", v.join("\n"));
}
