//! The regression corpus of hostile files (`tests/corpus/<target>/`, and the fuzzer's
//! findings under `tests/corpus/found/<target>/`): every file goes through its loader and
//! must fail with an error — not a panic, a hang or a huge allocation — that names the file
//! and says what `tests/corpus/expect.txt` says it must. Files too big to commit (a 50 000-deep
//! node hierarchy) are generated here.

use ibl_tests::loaders::{TARGETS, Target};
use ibl_tests::{repo_root, write_file};
use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A hostile file must be refused quickly (debug build, loaded machine: generous).
const FAST: Duration = Duration::from_secs(5);

/// `file | needle | needle …` lines: what each corpus file's error must contain.
fn expectations() -> BTreeMap<String, Vec<String>> {
    let text = std::fs::read_to_string(repo_root().join("tests/corpus/expect.txt"))
        .expect("tests/corpus/expect.txt");
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            let mut parts = l.split('|').map(|s| s.trim().to_owned());
            let file = parts.next().unwrap();
            (file, parts.filter(|s| !s.is_empty()).collect())
        })
        .collect()
}

/// Loads `path` with `t`, returning the error message, or a description of what went wrong
/// instead (success, panic, too slow).
fn refusal(t: &Target, path: &Path) -> Result<String, String> {
    let start = Instant::now();
    let result = catch_unwind(AssertUnwindSafe(|| (t.load)(path)));
    let took = start.elapsed();
    let msg = match result {
        Err(_) => return Err("panicked".into()),
        Ok(Ok(())) => return Err("loaded without an error".into()),
        Ok(Err(e)) => format!("{e:#}"),
    };
    if took > FAST {
        return Err(format!("took {took:?}: {msg}"));
    }
    Ok(msg)
}

fn corpus_files(t: &Target) -> Vec<PathBuf> {
    let root = repo_root().join("tests/corpus");
    let mut files = Vec::new();
    for dir in [root.join(t.name), root.join("found").join(t.name)] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == t.ext) {
                files.push(p);
            }
        }
    }
    files.sort();
    files
}

#[test]
fn every_corpus_file_is_refused_with_a_clear_error() {
    let expect = expectations();
    let root = repo_root().join("tests/corpus");
    let mut failures = Vec::new();
    let mut checked = 0;
    for t in TARGETS {
        for path in corpus_files(t) {
            let rel = path
                .strip_prefix(&root)
                .unwrap()
                .to_string_lossy()
                .into_owned();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let Some(needles) = expect.get(&rel) else {
                failures.push(format!("{rel}: not listed in tests/corpus/expect.txt"));
                continue;
            };
            checked += 1;
            match refusal(t, &path) {
                Err(what) => failures.push(format!("{rel}: {what}")),
                Ok(msg) => {
                    let missing: Vec<&String> = std::iter::once(&name)
                        .chain(needles)
                        .filter(|n| !msg.contains(n.as_str()))
                        .collect();
                    if !missing.is_empty() {
                        failures.push(format!("{rel}: error lacks {missing:?}: {msg}"));
                    }
                }
            }
        }
    }
    for rel in expect.keys() {
        if !root.join(rel).is_file() {
            failures.push(format!("{rel}: listed in expect.txt but missing"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(checked >= 60, "only {checked} corpus files found");
}

/// A chain of `depth` nodes (node i's child is i + 1), the last one holding a triangle.
fn deep_gltf(depth: usize) -> String {
    let mut nodes: Vec<String> = (0..depth - 1)
        .map(|i| format!("{{\"children\": [{}]}}", i + 1))
        .collect();
    nodes.push("{\"mesh\": 0}".into());
    format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}], "nodes": [{}],
"meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}}}]}}],
"accessors": [{{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]}}],
"bufferViews": [{{"buffer": 0, "byteLength": 36}}],
"buffers": [{{"uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA", "byteLength": 36}}]}}"#,
        nodes.join(",")
    )
}

#[test]
fn deep_hierarchies_are_refused_without_overflowing_the_stack() {
    let dir = tempfile::tempdir().unwrap();
    let gltf = ibl_tests::loaders::target("gltf").unwrap();
    let deep = write_file(dir.path(), "deep.gltf", deep_gltf(50_000));
    let msg = refusal(gltf, &deep).unwrap_or_else(|e| panic!("deep.gltf: {e}"));
    let limit = ibl_scene::MAX_NODE_DEPTH;
    assert!(
        msg.contains("deep.gltf") && msg.contains(&format!("{} levels deep", limit + 1)),
        "{msg}"
    );
    // At the limit the chain loads, with the triangle where the chain puts it.
    let ok = write_file(dir.path(), "ok.gltf", deep_gltf(limit));
    let scene = ibl_scene::Scene::load(&ok).unwrap();
    assert_eq!(scene.triangle_count(), 1);
}
