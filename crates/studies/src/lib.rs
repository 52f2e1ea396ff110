//! `studies` — the studies that `repro run` knows, one module each. A study
//! maps experiment parameters to engine setups and implements its stages
//! (`pipeline::Stage`); the pipeline never sees physics.

pub mod kiln;
pub mod walkers;

mod fingerprints {
    include!(concat!(env!("OUT_DIR"), "/fingerprints.rs"));
}

/// Fingerprint of a stage: the given source files of this crate (paths under
/// `src/`) plus the fingerprints of the crates it calls.
pub fn stage_fingerprint(files: &[&str], crates: &[&str]) -> String {
    let mut s = String::new();
    for f in files {
        let fp = fingerprints::FILES
            .iter()
            .find(|(p, _)| p == f)
            .map(|(_, h)| *h)
            .unwrap_or_else(|| panic!("no source file {f}"));
        s.push_str(f);
        s.push('=');
        s.push_str(fp);
        s.push('\n');
    }
    for c in crates {
        s.push_str(c);
        s.push('\n');
    }
    fingerprint::hash_hex(s.as_bytes())
}

/// Every study of this build, for the pipeline's registry.
pub fn registry() -> Vec<Box<dyn pipeline::Study>> {
    vec![Box::new(walkers::RandomWalkers), Box::new(kiln::Kiln)]
}
