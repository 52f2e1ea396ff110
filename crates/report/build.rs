//! Build script: this crate's code fingerprint (source without comments and layout) for cache keys.
fn main() {
    fingerprint::emit_crate();
}
