//! Helpers shared by the integration tests in `tests/tests/`: where the shared real-world
//! assets live (with a loud notice when they are absent), and small scene-writing helpers.

use std::path::{Path, PathBuf};

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The shared real-world assets: `$IBL_SHARED_ASSETS`, else `../shared/assets` beside the
/// checkout.
pub fn shared_assets_dir() -> PathBuf {
    match std::env::var_os("IBL_SHARED_ASSETS") {
        Some(p) => PathBuf::from(p),
        None => repo_root().join("../shared/assets"),
    }
}

/// A file under the shared assets, or `None` with a visible notice on stderr when the
/// assets are not there (CI has them; a bare clone may not).
pub fn shared_asset(rel: &str) -> Option<PathBuf> {
    let p = shared_assets_dir().join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "NOTICE: shared asset {} is absent; skipping the part of this test that needs it",
            p.display()
        );
        None
    }
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write_file(dir: &Path, name: &str, text: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write test file");
    p
}
