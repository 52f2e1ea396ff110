//! `studies` — the studies that `repro run` knows, one module each. A study
//! maps experiment parameters to engine setups and implements its stages
//! (`pipeline::Stage`); the pipeline never sees physics.

pub mod kiln;
pub mod planned;
pub mod walkers;

mod fingerprints {
    include!(concat!(env!("OUT_DIR"), "/fingerprints.rs"));
}

/// Fingerprint of a stage: the given source files of this crate (paths under
/// `src/`), the fingerprints of the crates it calls and the declarations of
/// the tables it writes or reads (each table on its own, so editing one table
/// re-runs only the stages that touch it).
pub fn stage_fingerprint(
    files: &[&str],
    crates: &[&str],
    tables: &[&contract::TableDecl],
) -> String {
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
    for t in tables {
        s.push_str(&format!("table {}={}\n", t.name, t.fingerprint()));
    }
    fingerprint::hash_hex(s.as_bytes())
}

/// The registry: every study of this build, in report order. The pipeline
/// takes its stage kinds from here and the report its sections; adding a
/// study is one module and one line here.
pub fn registry() -> Vec<Box<dyn pipeline::Study>> {
    vec![
        Box::new(kiln::Kiln),
        Box::new(planned::Planned(&planned::STIRRER)),
        Box::new(planned::Planned(&planned::AZEMA)),
        Box::new(planned::Planned(&planned::KRUYT)),
        Box::new(walkers::RandomWalkers),
    ]
}
