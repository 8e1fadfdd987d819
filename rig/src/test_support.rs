//! Helpers for the crate's own unit tests.

/// The cases of a property test: `default` in a normal run, `PROPTEST_CASES` where it is set,
/// so a stress run reaches every property test (`PROPTEST_CASES=20000 cargo test -p
/// evshutter-rig`). proptest reads that variable only for tests without a config of their own.
pub(crate) fn proptest_cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
