fn main() {
    fingerprint::emit_crate();
}
