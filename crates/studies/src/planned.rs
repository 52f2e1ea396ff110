//! Studies of the mission that have no stages yet: they are in the registry
//! so that the report gives each its section ("not run yet") from the same
//! list that the pipeline reads. A study moves out of here when it lands.

use pipeline::{Stage, Study};

/// A declared study without stages.
pub struct Planned(pub &'static contract::StudyDecl);

impl Study for Planned {
    fn decl(&self) -> &'static contract::StudyDecl {
        self.0
    }
    fn stages(&self) -> Vec<(&'static str, Box<dyn Stage>)> {
        vec![]
    }
}

pub static AZEMA: contract::StudyDecl = contract::StudyDecl {
    name: "azema",
    title: "Study 3: binary disk / rounded-cap rectangle mixtures under biaxial compression (Azéma et al. 2016)",
    summary: "strength, packing fraction, fabric and force anisotropies, stress partition",
    params: &[],
    tables: &[],
};
