//! Helpers shared by the integration tests in `tests/tests/`: where the shared real-world
//! assets live, and a loud notice when they are absent.

use std::path::PathBuf;

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ has a parent").to_path_buf()
}

/// `../shared/assets/<rel>` beside the checkout, or `None` (with a visible notice on stderr)
/// when the shared assets are not there. CI has them; a bare clone may not.
pub fn shared_asset(rel: &str) -> Option<PathBuf> {
    let p = repo_root().join("../shared/assets").join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("NOTICE: shared asset {} is absent; skipping the part of this test that needs it", p.display());
        None
    }
}
