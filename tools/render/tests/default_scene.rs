//! The built-in default scene: a `render` binary copied to an empty folder, far from any
//! checkout, renders with no scene argument exactly the image the checkout's
//! `scenes/default.toml` gives.

use std::path::Path;
use std::process::Command;

mod common;
use common::{render, stderr};

#[test]
fn a_copied_binary_renders_the_default_scene_bit_identically() {
    let alone = tempfile::tempdir().unwrap();
    let bin = alone.path().join("render");
    std::fs::copy(env!("CARGO_BIN_EXE_render"), &bin).unwrap();
    let o = Command::new(&bin)
        // One sample per pixel (of the scene's 64) keeps the test quick; everything else is
        // the scene's own.
        .args(["-o", "default.pfm", "--spp", "1"])
        .current_dir(alone.path())
        .env("HOME", alone.path())
        .output()
        .expect("run the copied render");
    assert!(o.status.success(), "{}", stderr(&o));
    let left: Vec<_> = std::fs::read_dir(alone.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 2, "only the binary and its image: {left:?}");

    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/default.toml");
    let reference = tempfile::tempdir().unwrap();
    let o = render(
        &[scene.to_str().unwrap(), "-o", "ref.pfm", "--spp", "1"],
        reference.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let built_in = std::fs::read(alone.path().join("default.pfm")).unwrap();
    let shipped = std::fs::read(reference.path().join("ref.pfm")).unwrap();
    // 768 × 320 float RGB after a short header: the whole default render, not a stub.
    assert!(built_in.len() > 768 * 320 * 12, "{} bytes", built_in.len());
    assert!(
        built_in == shipped,
        "the built-in default scene renders differently from scenes/default.toml"
    );
}
