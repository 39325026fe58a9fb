//! Locating the real-data fixtures in `../shared/fixtures` (beside the checkout) for tests.
//!
//! The fixtures are not part of the repository. On a user's fresh clone they are absent and
//! the tests that need them are skipped, saying so in one line. With
//! `SCOUT_REQUIRE_FIXTURES=1` (CI sets it) a missing folder fails the test instead.

use std::path::PathBuf;

/// The fixtures root: `$SCOUT_FIXTURES`, or `shared/fixtures` beside the workspace root.
pub fn root() -> PathBuf {
    if let Some(dir) = std::env::var_os("SCOUT_FIXTURES") {
        return PathBuf::from(dir);
    }
    // crates/scout-types -> workspace root -> its parent, where shared/ lies.
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/fixtures")
}

/// The fixture folder `sub` (e.g. `"sick"`, `"nmea"`, `"barn/worlds"`), or `None` after
/// printing a one-line skip notice. Panics (fails the test) when the folder is missing and
/// `SCOUT_REQUIRE_FIXTURES=1`.
#[allow(clippy::panic)]
pub fn dir(sub: &str) -> Option<PathBuf> {
    let path = root().join(sub);
    if path.is_dir() {
        return Some(path);
    }
    if std::env::var("SCOUT_REQUIRE_FIXTURES").as_deref() == Ok("1") {
        panic!(
            "fixture folder {} is missing and SCOUT_REQUIRE_FIXTURES=1",
            path.display()
        );
    }
    eprintln!(
        "skipped: fixture folder {} not found (set SCOUT_REQUIRE_FIXTURES=1 to fail instead)",
        path.display()
    );
    None
}
