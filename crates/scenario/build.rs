//! Build script: exports `CODE_FINGERPRINT`, the fingerprint of `src/`, for cache keys.

fn main() {
    fingerprint::emit_crate();
}
