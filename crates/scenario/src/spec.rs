//! The scenario schema and its checked reader.

use crate::ScenarioError;
use yamlcheck::{Map, Node, Problems};

#[derive(Clone, Debug, PartialEq)]
pub struct MaterialSpec {
    pub name: String,
    pub density: f64,
    pub youngs_modulus: Option<f64>,
    pub poisson_ratio: Option<f64>,
    pub line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ContactSpec {
    /// `model: linear | hertz_mindlin`.
    pub model: dem::LawKind,
    pub restitution: f64,
    pub friction: f64,
    pub kn: Option<f64>,
    pub kt: Option<f64>,
    pub kt_over_kn: f64,
    /// `tangential_damping: from_kt (default) | equal_normal | none`.
    pub tangential_damping: dem::TangentialDamping,
    pub limit_force: bool,
}

/// Override of the contact constants for one pair of materials.
#[derive(Clone, Debug, PartialEq)]
pub struct InteractionSpec {
    pub between: [String; 2],
    pub friction: Option<f64>,
    pub restitution: Option<f64>,
    pub kn: Option<f64>,
    pub kt: Option<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ParticleSpec {
    pub id: u64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub omega: [f64; 3],
    pub radius: f64,
    pub material: String,
    pub tag: u32,
    /// Disk/sphere, or (2D) a rounded-cap rectangle: `shape: {type: rcr,
    /// length, cap_radius}` (its `radius` is then the bounding radius,
    /// L/2 + R′, and may be left out).
    pub shape: dem::Shape,
    /// Orientation angle (rad, 2D).
    pub angle: f64,
    pub line: usize,
    pub col: usize,
}

/// Random packing of a region (see `dem::packing`).
#[derive(Clone, Debug, PartialEq)]
pub struct PackingSpec {
    pub count: usize,
    pub material: String,
    pub seed: u64,
    pub region: dem::packing::Region,
    pub size: dem::packing::SizeDistribution,
    pub tag: u32,
    pub first_id: u64,
}

#[derive(Clone, Debug, PartialEq)]
pub enum WallKind {
    Plane {
        point: [f64; 3],
        normal: [f64; 3],
    },
    Cylinder {
        point: [f64; 3],
        axis: [f64; 3],
        radius: f64,
    },
    /// A line (2D) or plane driven along its normal:
    /// `{type: line, point, normal, control: {velocity: V} | {stress: S}}`
    /// (`dem::ControlledPlane`).
    Line {
        point: [f64; 3],
        normal: [f64; 3],
        control: LineControl,
    },
    /// A triangle mesh read from an STL file (binary or ASCII), placed as
    /// the file has it; `point` is a point of its rotation axis.
    Mesh {
        point: [f64; 3],
        /// The file as the scenario names it (relative to the scenario's directory).
        file: String,
        mesh: MeshData,
    },
}

/// How a `line` wall moves: at a velocity along its normal (> 0 into the
/// particles), or holding a stress (N/m in 2D) with the servo's response
/// time (s; default 20 Δt), integral time (in response times; default 0)
/// and speed cap (m/s; default 1 % of the smallest radius per step).
#[derive(Clone, Debug, PartialEq)]
pub enum LineControl {
    Velocity(f64),
    Stress {
        stress: f64,
        response: Option<f64>,
        integral: f64,
        max_speed: Option<f64>,
    },
}

/// A checked triangle mesh (shared, not copied, between clones of a scenario).
#[derive(Clone, Debug)]
pub struct MeshData(pub std::sync::Arc<dem::TriangleMesh>);

impl PartialEq for MeshData {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
            || (self.0.triangles() == other.0.triangles()
                && self.0.vertices().eq(other.0.vertices()))
    }
}

/// Read an STL file (binary or ASCII) into a checked mesh: every problem of
/// the mesh (degenerate triangles, coordinates that are not finite) at once.
pub fn read_stl(path: &std::path::Path) -> Result<dem::TriangleMesh, String> {
    let mut f =
        std::fs::File::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let m = stl_io::read_stl(&mut f)
        .map_err(|e| format!("{} is not a readable STL file: {e}", path.display()))?;
    let vertices: Vec<[f64; 3]> = m
        .vertices
        .iter()
        .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64])
        .collect();
    let triangles: Vec<[u32; 3]> = m
        .faces
        .iter()
        .map(|t| t.vertices.map(|i| i as u32))
        .collect();
    dem::TriangleMesh::new(vertices, triangles).map_err(|e| format!("{}: {e}", path.display()))
}

#[derive(Clone, Debug, PartialEq)]
pub struct WallSpec {
    pub kind: WallKind,
    pub friction: Option<f64>,
    pub restitution: Option<f64>,
    pub kn: Option<f64>,
    pub kt: Option<f64>,
    pub material: Option<String>,
    /// Surface rotation rate (rad/s) about `rotation_axis` through `point`.
    pub angular_velocity: f64,
    pub rotation_axis: [f64; 3],
    pub velocity: [f64; 3],
    pub line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub enum DtSpec {
    Seconds(f64),
    FractionOfCritical(f64),
}

#[derive(Clone, Debug, PartialEq)]
pub struct OutputSpec {
    pub frames_every: Option<f64>,
    pub contacts_every: Option<f64>,
    /// Also write the run as ParaView files into `OUT/vtk/` (`repro export
    /// vtk` of the run directory, done at the end of the run).
    pub vtk: bool,
}

/// A checked scenario file.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub file: String,
    pub dimension: usize,
    pub duration: f64,
    pub dt: DtSpec,
    pub dt_pos: (usize, usize),
    pub gravity: [f64; 3],
    pub materials: Vec<MaterialSpec>,
    pub contact: ContactSpec,
    pub interactions: Vec<InteractionSpec>,
    pub particles: Vec<ParticleSpec>,
    pub packings: Vec<PackingSpec>,
    pub walls: Vec<WallSpec>,
    pub output: OutputSpec,
    /// 2D only: `sphere` (spheres restricted to the plane) or `disk`.
    pub mass_model: dem::MassModel,
    pub skin: Option<f64>,
    pub max_overlap_fraction: f64,
}

/// Read and check a scenario file.
pub fn load(path: &std::path::Path) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.display().to_string(),
        source,
    })?;
    load_str(&text, &path.display().to_string())
}

fn pad3(v: &[f64]) -> [f64; 3] {
    [
        v.first().copied().unwrap_or(0.0),
        v.get(1).copied().unwrap_or(0.0),
        v.get(2).copied().unwrap_or(0.0),
    ]
}

/// Check scenario text; `file` names it in messages.
pub fn load_str(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
    let mut p = Problems::new(file);
    let root = match yamlcheck::parse(text) {
        Ok(r) => r,
        Err((line, col, msg)) => {
            p.at(line, col, "", format!("YAML syntax error: {msg}"));
            return Err(ScenarioError::Invalid(p));
        }
    };
    let Some(mut m) = Map::open(&root, "", &mut p) else {
        return Err(ScenarioError::Invalid(p));
    };
    let dimension = match m.u64("dimension", &mut p) {
        Some(2) => 2,
        Some(3) => 3,
        Some(d) => {
            m.check("dimension", d as f64, false, "must be 2 or 3", &mut p);
            3
        }
        None => 3,
    };
    let dim = dimension;
    let duration = m.positive("duration", &mut p).unwrap_or(0.0);
    let (dt, dt_pos) = read_dt(&mut m, &mut p);
    let gravity = m
        .vector("gravity", dim, false, &mut p)
        .map(|v| pad3(&v))
        .unwrap_or([0.0; 3]);
    let materials = read_materials(&mut m, &mut p);
    let contact = read_contact(&mut m, &mut p);
    let mat_names: Vec<&str> = materials.iter().map(|x| x.name.as_str()).collect();
    let interactions = read_interactions(&mut m, &mat_names, &mut p);
    let particles = read_particles(&mut m, dim, &mat_names, &mut p);
    let packings = read_packings(&mut m, dim, &mat_names, &mut p);
    let base = std::path::Path::new(file)
        .parent()
        .map(|d| d.to_path_buf())
        .unwrap_or_default();
    let walls = read_walls(&mut m, dim, &mat_names, &base, &mut p);
    let output = match m.get("output") {
        None => OutputSpec {
            frames_every: None,
            contacts_every: None,
            vtk: false,
        },
        Some(n) => match Map::open(n, "output", &mut p) {
            None => OutputSpec {
                frames_every: None,
                contacts_every: None,
                vtk: false,
            },
            Some(mut o) => {
                let fe = o
                    .f64_opt("frames_every", &mut p)
                    .and_then(|v| o.check("frames_every", v, v > 0.0, "must be positive", &mut p));
                let ce = o.f64_opt("contacts_every", &mut p).and_then(|v| {
                    o.check("contacts_every", v, v > 0.0, "must be positive", &mut p)
                });
                let vtk = o.bool_opt("vtk", &mut p).unwrap_or(false);
                o.finish(&mut p);
                OutputSpec {
                    frames_every: fe,
                    contacts_every: ce,
                    vtk,
                }
            }
        },
    };
    let mass_model = match m.choice("mass_model", &["sphere", "disk"], false, &mut p) {
        Some("disk") => {
            if dim != 2 {
                p.node(
                    m.get("mass_model").unwrap(),
                    "mass_model",
                    "`disk` is only meaningful with dimension: 2",
                );
            }
            let t = m
                .f64_opt("thickness", &mut p)
                .and_then(|v| m.check("thickness", v, v > 0.0, "must be positive", &mut p))
                .unwrap_or(1.0);
            dem::MassModel::Disk { thickness: t }
        }
        _ => {
            // `thickness` only means something for disks: not silently ignored
            if let Some(n) = m.get("thickness") {
                p.node(
                    n,
                    "thickness",
                    "only used with `mass_model: disk` (dimension 2): remove it, or set the mass model",
                );
            }
            dem::MassModel::Sphere
        }
    };
    let skin = m
        .f64_opt("skin", &mut p)
        .and_then(|v| m.check("skin", v, v >= 0.0, "must be ≥ 0", &mut p));
    let max_overlap_fraction = m
        .f64_in("max_overlap_fraction", 0.0, 1.0, &mut p)
        .unwrap_or(0.4);
    if particles.is_empty()
        && packings.is_empty()
        && !p
            .list
            .iter()
            .any(|x| x.path.starts_with("particles") || x.path.starts_with("packing"))
    {
        p.node(
            &root,
            "particles",
            "no particles: give `particles` or `packing`",
        );
    }
    m.finish(&mut p);
    if !p.is_empty() {
        return Err(ScenarioError::Invalid(p));
    }
    Ok(Scenario {
        file: file.to_string(),
        dimension,
        duration,
        dt,
        dt_pos,
        gravity,
        materials,
        contact,
        interactions,
        particles,
        packings,
        walls,
        output,
        mass_model,
        skin,
        max_overlap_fraction,
    })
}

fn read_dt(m: &mut Map, p: &mut Problems) -> (DtSpec, (usize, usize)) {
    let Some(n) = m.get("dt") else {
        p.node(
            m.node,
            "dt",
            "missing required key (seconds, or {fraction_of_critical: f})",
        );
        return (DtSpec::Seconds(0.0), (1, 1));
    };
    let pos = (n.line, n.col);
    if let Some(v) = n.as_f64() {
        if v <= 0.0 {
            p.node(n, "dt", format!("must be positive (got {v})"));
        }
        return (DtSpec::Seconds(v), pos);
    }
    match Map::open(n, "dt", p) {
        Some(mut d) => {
            let f = d.positive("fraction_of_critical", p).unwrap_or(0.0);
            d.finish(p);
            (DtSpec::FractionOfCritical(f), pos)
        }
        None => (DtSpec::Seconds(0.0), pos),
    }
}

fn read_materials(m: &mut Map, p: &mut Problems) -> Vec<MaterialSpec> {
    let mut out = vec![];
    let Some(n) = m.get("materials") else {
        p.node(m.node, "materials", "missing required key");
        return out;
    };
    let Some(mm) = Map::open(n, "materials", p) else {
        return out;
    };
    for (k, v) in mm.entries() {
        let path = format!("materials.{}", k.name);
        let Some(mut x) = Map::open(v, &path, p) else {
            continue;
        };
        let density = x.positive("density", p).unwrap_or(1.0);
        let y = x
            .f64_opt("youngs_modulus", p)
            .and_then(|v| x.check("youngs_modulus", v, v > 0.0, "must be positive", p));
        let nu = x.f64_in("poisson_ratio", -1.0, 0.5, p);
        x.finish(p);
        out.push(MaterialSpec {
            name: k.name.clone(),
            density,
            youngs_modulus: y,
            poisson_ratio: nu,
            line: k.line,
        });
    }
    if out.is_empty() {
        p.node(n, "materials", "at least one material is needed");
    }
    out
}

fn read_contact(m: &mut Map, p: &mut Problems) -> ContactSpec {
    let mut c = ContactSpec {
        model: dem::LawKind::Linear,
        restitution: 1.0,
        friction: 0.0,
        kn: None,
        kt: None,
        kt_over_kn: 2.0 / 7.0,
        tangential_damping: dem::TangentialDamping::FromKt,
        limit_force: false,
    };
    let Some(n) = m.get("contact") else {
        p.node(m.node, "contact", "missing required key");
        return c;
    };
    let Some(mut x) = Map::open(n, "contact", p) else {
        return c;
    };
    // each name maps to one variant; `choice` has already refused any other
    c.model = match x.choice("model", &["linear", "hertz_mindlin"], true, p) {
        Some("hertz_mindlin") => dem::LawKind::HertzMindlin,
        _ => dem::LawKind::Linear,
    };
    c.restitution = x.f64_in("restitution", 0.0, 1.0, p).unwrap_or(1.0);
    c.friction = x
        .f64_opt("friction", p)
        .and_then(|v| x.check("friction", v, v >= 0.0, "must be ≥ 0", p))
        .unwrap_or(0.0);
    c.kn = x
        .f64_opt("kn", p)
        .and_then(|v| x.check("kn", v, v > 0.0, "must be positive", p));
    c.kt = x
        .f64_opt("kt", p)
        .and_then(|v| x.check("kt", v, v >= 0.0, "must be ≥ 0", p));
    if let Some(r) = x
        .f64_opt("kt_over_kn", p)
        .and_then(|v| x.check("kt_over_kn", v, v >= 0.0, "must be ≥ 0", p))
    {
        c.kt_over_kn = r;
    }
    const DAMPING: [(&str, dem::TangentialDamping); 3] = [
        ("from_kt", dem::TangentialDamping::FromKt),
        ("equal_normal", dem::TangentialDamping::EqualNormal),
        ("none", dem::TangentialDamping::None),
    ];
    let names = DAMPING.map(|(n, _)| n);
    if let Some(name) = x.choice("tangential_damping", &names, false, p) {
        if let Some((_, d)) = DAMPING.iter().find(|(n, _)| *n == name) {
            c.tangential_damping = *d;
        }
    }
    c.limit_force = x.bool_opt("limit_force", p).unwrap_or(false);
    if c.model == dem::LawKind::Linear && c.kn.is_none() && !x.has("kn") {
        p.node(n, "contact.kn", "the linear model needs `kn` (N/m)");
    }
    if c.model == dem::LawKind::Linear {
        if let (Some(_), Some(key)) = (x.key("kt"), x.key("kt_over_kn")) {
            p.at(
                key.line,
                key.col,
                "contact.kt_over_kn",
                "give `kt` or `kt_over_kn`, not both (which one would win is not obvious)",
            );
        }
    }
    if c.model == dem::LawKind::HertzMindlin {
        for k in ["kn", "kt", "kt_over_kn"] {
            if let Some(key) = x.key(k) {
                p.at(
                    key.line,
                    key.col,
                    &format!("contact.{k}"),
                    "not used by hertz_mindlin (stiffness comes from the materials)",
                );
            }
        }
    }
    x.finish(p);
    c
}

fn material_ref(n: &Node, path: &str, names: &[&str], p: &mut Problems) -> Option<String> {
    match n.as_str() {
        Some(s) if names.contains(&s) => Some(s.to_string()),
        Some(s) => {
            let hint = yamlcheck::did_you_mean(s, names);
            p.node(
                n,
                path,
                format!(
                    "unknown material `{s}` (defined: {}){hint}",
                    names.join(", ")
                ),
            );
            None
        }
        None => {
            p.node(
                n,
                path,
                format!("expected a material name, found {}", n.kind()),
            );
            None
        }
    }
}

fn read_interactions(m: &mut Map, names: &[&str], p: &mut Problems) -> Vec<InteractionSpec> {
    let mut out = vec![];
    let Some(n) = m.get("interactions") else {
        return out;
    };
    let Some(items) = n.as_seq() else {
        p.node(
            n,
            "interactions",
            format!("expected a list, found {}", n.kind()),
        );
        return out;
    };
    for (k, it) in items.iter().enumerate() {
        let path = format!("interactions[{k}]");
        let Some(mut x) = Map::open(it, &path, p) else {
            continue;
        };
        let pair = match x.get("between").and_then(|b| b.as_seq()) {
            Some(v) if v.len() == 2 => {
                let a = material_ref(&v[0], &format!("{path}.between[0]"), names, p);
                let b = material_ref(&v[1], &format!("{path}.between[1]"), names, p);
                a.zip(b).map(|(a, b)| [a, b])
            }
            _ => {
                p.node(
                    it,
                    &format!("{path}.between"),
                    "expected a list of two material names",
                );
                None
            }
        };
        let ContactOverrides {
            friction,
            restitution,
            kn,
            kt,
        } = read_overrides(&mut x, p);
        x.finish(p);
        if let Some(between) = pair {
            out.push(InteractionSpec {
                between,
                friction,
                restitution,
                kn,
                kt,
            });
        }
    }
    out
}

fn read_particles(m: &mut Map, dim: usize, names: &[&str], p: &mut Problems) -> Vec<ParticleSpec> {
    let mut out = vec![];
    let Some(n) = m.get("particles") else {
        return out;
    };
    let Some(items) = n.as_seq() else {
        p.node(
            n,
            "particles",
            format!("expected a list, found {}", n.kind()),
        );
        return out;
    };
    let mut ids: Vec<(u64, usize)> = vec![];
    for (k, it) in items.iter().enumerate() {
        let path = format!("particles[{k}]");
        let Some(mut x) = Map::open(it, &path, p) else {
            continue;
        };
        let id = x.u64_opt("id", p).unwrap_or(k as u64);
        if let Some((_, line)) = ids.iter().find(|(i, _)| *i == id) {
            p.node(
                it,
                &format!("{path}.id"),
                format!("duplicate particle id {id} (first on line {line})"),
            );
        }
        ids.push((id, it.line));
        let position = x.vector("position", dim, true, p).map(|v| pad3(&v));
        let velocity = x
            .vector("velocity", dim, false, p)
            .map(|v| pad3(&v))
            .unwrap_or([0.0; 3]);
        let omega = if dim == 2 {
            x.f64_opt("omega", p)
                .map(|w| [0.0, 0.0, w])
                .unwrap_or([0.0; 3])
        } else {
            x.vector("omega", 3, false, p)
                .map(|v| pad3(&v))
                .unwrap_or([0.0; 3])
        };
        let shape = match x.get("shape") {
            None => Some(dem::Shape::Round),
            Some(sn) => read_shape(sn, &format!("{path}.shape"), dim, p),
        };
        let angle = if dim == 2 {
            x.f64_opt("angle", p).unwrap_or(0.0)
        } else {
            0.0
        };
        let radius = match shape {
            Some(s @ dem::Shape::Rcr { .. }) if x.get("radius").is_none() => {
                Some(s.bounding_radius(0.0))
            }
            _ => x.positive("radius", p),
        };
        if let (Some(s @ dem::Shape::Rcr { .. }), Some(r)) = (shape, radius)
            && (r - s.bounding_radius(0.0)).abs() > 1e-12 * r
        {
            p.node(
                it,
                &format!("{path}.radius"),
                format!(
                    "an rcr's radius is its bounding radius L/2 + R′ = {} (got {r}); leave it out",
                    s.bounding_radius(0.0)
                ),
            );
        }
        let material = match x.get("material") {
            Some(mn) => material_ref(mn, &format!("{path}.material"), names, p),
            None if names.len() == 1 => Some(names[0].to_string()),
            None => {
                p.node(
                    it,
                    &format!("{path}.material"),
                    "missing required key (several materials are defined)",
                );
                None
            }
        };
        let tag = x.u64_opt("tag", p).unwrap_or(0) as u32;
        x.finish(p);
        if let (Some(position), Some(radius), Some(material), Some(shape)) =
            (position, radius, material, shape)
        {
            out.push(ParticleSpec {
                id,
                position,
                velocity,
                omega,
                radius,
                material,
                tag,
                shape,
                angle,
                line: it.line,
                col: it.col,
            });
        }
    }
    out
}

/// `shape: {type: rcr, length: L, cap_radius: R′}` (2D only).
fn read_shape(n: &Node, path: &str, dim: usize, p: &mut Problems) -> Option<dem::Shape> {
    let mut x = Map::open(n, path, p)?;
    let kind = x.choice("type", &["disk", "sphere", "rcr"], true, p);
    let out = match kind {
        Some("rcr") => {
            if dim != 2 {
                p.node(n, &format!("{path}.type"), "an rcr needs dimension: 2");
            }
            let length = x.f64_opt("length", p);
            let cap = x.f64_opt("cap_radius", p);
            if length.is_none() {
                p.node(n, &format!("{path}.length"), "missing required key");
            }
            if cap.is_none() {
                p.node(n, &format!("{path}.cap_radius"), "missing required key");
            }
            match (length, cap) {
                (Some(length), Some(cap_radius)) => {
                    let s = dem::Shape::Rcr { length, cap_radius };
                    match s.problem() {
                        Some(why) => {
                            let key = if cap_radius > 0.0 {
                                "length"
                            } else {
                                "cap_radius"
                            };
                            let at = x.get(key).unwrap_or(n);
                            p.node(at, &format!("{path}.{key}"), why);
                            None
                        }
                        None => Some(s),
                    }
                }
                _ => None,
            }
        }
        Some(_) => Some(dem::Shape::Round),
        None => None,
    };
    x.finish(p);
    out
}

fn read_region(n: &Node, path: &str, dim: usize, p: &mut Problems) -> Option<dem::packing::Region> {
    let mut x = Map::open(n, path, p)?;
    let kind = x.choice("type", &["box", "cylinder"], true, p);
    let r = match kind {
        Some("box") => {
            let lo = x.vector("lo", dim, true, p);
            let hi = x.vector("hi", dim, true, p);
            lo.zip(hi).map(|(lo, hi)| dem::packing::Region::Box {
                lo: pad3(&lo),
                hi: pad3(&hi),
            })
        }
        Some("cylinder") => {
            let center = x.vector("center", dim, true, p);
            let radius = x.positive("radius", p);
            let axis = x
                .choice("axis", &["x", "y", "z"], dim == 3, p)
                .map(|a| match a {
                    "x" => 0,
                    "y" => 1,
                    _ => 2,
                });
            let lo = x.f64_opt("lo", p).unwrap_or(f64::NEG_INFINITY);
            let hi = x.f64_opt("hi", p).unwrap_or(f64::INFINITY);
            let max_height = x.f64_opt("max_height", p).unwrap_or(f64::INFINITY);
            if dim == 3 && (!lo.is_finite() || !hi.is_finite()) {
                p.node(
                    n,
                    path,
                    "a 3D cylinder region needs `lo` and `hi` along its axis",
                );
            }
            center
                .zip(radius)
                .map(|(c, radius)| dem::packing::Region::Cylinder {
                    center: pad3(&c),
                    axis: axis.unwrap_or(0),
                    radius,
                    lo,
                    hi,
                    max_height,
                })
        }
        _ => None,
    };
    x.finish(p);
    r
}

fn read_size(n: &Node, path: &str, p: &mut Problems) -> Option<dem::packing::SizeDistribution> {
    use dem::packing::SizeDistribution as S;
    let mut x = Map::open(n, path, p)?;
    let kind = x.choice(
        "distribution",
        &["mono", "truncated_lognormal", "uniform_by_volume"],
        true,
        p,
    );
    let s = match kind {
        Some("mono") => x.positive("radius", p).map(|radius| S::Mono { radius }),
        Some("truncated_lognormal") => {
            let mean = x.positive("mean", p);
            let som = x.positive("std_over_mean", p);
            let ratio = x.f64_opt("max_over_min", p).unwrap_or(1.4);
            mean.zip(som).map(|(mean, s)| S::kiln(mean, s, ratio))
        }
        Some("uniform_by_volume") => {
            let a = x.positive("r_min", p);
            let b = x.positive("r_max", p);
            match a.zip(b) {
                Some((a, b)) if b >= a => Some(S::UniformByVolume { r_min: a, r_max: b }),
                Some(_) => {
                    p.node(n, &format!("{path}.r_max"), "must be ≥ r_min");
                    None
                }
                None => None,
            }
        }
        _ => None,
    };
    x.finish(p);
    s
}

fn read_packings(m: &mut Map, dim: usize, names: &[&str], p: &mut Problems) -> Vec<PackingSpec> {
    let mut out = vec![];
    let Some(n) = m.get("packing") else {
        return out;
    };
    let items: Vec<&Node> = match n.as_seq() {
        Some(v) => v.iter().collect(),
        None => vec![n],
    };
    for (k, it) in items.into_iter().enumerate() {
        let path = format!("packing[{k}]");
        let Some(mut x) = Map::open(it, &path, p) else {
            continue;
        };
        let count = x.u64("count", p).map(|c| c as usize);
        let material = match x.get("material") {
            Some(mn) => material_ref(mn, &format!("{path}.material"), names, p),
            None if names.len() == 1 => Some(names[0].to_string()),
            None => {
                p.node(it, &format!("{path}.material"), "missing required key");
                None
            }
        };
        let seed = x.u64_opt("seed", p).unwrap_or(0);
        let tag = x.u64_opt("tag", p).unwrap_or(0) as u32;
        let first_id = x.u64_opt("first_id", p).unwrap_or(0);
        let region = x
            .get("region")
            .and_then(|r| read_region(r, &format!("{path}.region"), dim, p));
        if !x.has("region") {
            p.node(it, &format!("{path}.region"), "missing required key");
        }
        let size = x
            .get("size")
            .and_then(|r| read_size(r, &format!("{path}.size"), p));
        if !x.has("size") {
            p.node(it, &format!("{path}.size"), "missing required key");
        }
        x.finish(p);
        if let (Some(count), Some(material), Some(region), Some(size)) =
            (count, material, region, size)
        {
            out.push(PackingSpec {
                count,
                material,
                seed,
                region,
                size,
                tag,
                first_id,
            });
        }
    }
    out
}

/// The per-pair or per-wall contact parameters that override `contact:`.
/// `{velocity: V}` or `{stress: S, response?, integral?, max_speed?}`.
fn read_line_control(n: &Node, path: &str, p: &mut Problems) -> Option<LineControl> {
    let mut x = Map::open(n, path, p)?;
    let velocity = x.f64_opt("velocity", p);
    let stress = x.f64_opt("stress", p);
    let out = match (velocity, stress) {
        (Some(v), None) => Some(LineControl::Velocity(v)),
        (None, Some(stress)) => {
            let response = x.f64_opt("response", p);
            let integral = x.f64_opt("integral", p).unwrap_or(0.0);
            let max_speed = x.f64_opt("max_speed", p);
            for (key, v) in [("response", response), ("max_speed", max_speed)] {
                if let Some(v) = v
                    && !(v > 0.0)
                {
                    p.node(
                        x.get(key).unwrap_or(n),
                        &format!("{path}.{key}"),
                        format!("must be > 0 (got {v})"),
                    );
                }
            }
            if !(integral >= 0.0) {
                p.node(
                    x.get("integral").unwrap_or(n),
                    &format!("{path}.integral"),
                    format!("must be ≥ 0 (got {integral})"),
                );
            }
            Some(LineControl::Stress {
                stress,
                response,
                integral,
                max_speed,
            })
        }
        _ => {
            p.node(
                n,
                path,
                "give exactly one of velocity: V (m/s) or stress: S (N/m)",
            );
            None
        }
    };
    x.finish(p);
    out
}

struct ContactOverrides {
    friction: Option<f64>,
    restitution: Option<f64>,
    kn: Option<f64>,
    kt: Option<f64>,
}

fn read_overrides(x: &mut Map, p: &mut Problems) -> ContactOverrides {
    ContactOverrides {
        friction: x
            .f64_opt("friction", p)
            .and_then(|v| x.check("friction", v, v >= 0.0, "must be ≥ 0", p)),
        restitution: x.f64_in("restitution", 0.0, 1.0, p),
        kn: x
            .f64_opt("kn", p)
            .and_then(|v| x.check("kn", v, v > 0.0, "must be positive", p)),
        kt: x
            .f64_opt("kt", p)
            .and_then(|v| x.check("kt", v, v >= 0.0, "must be ≥ 0", p)),
    }
}

fn read_walls(
    m: &mut Map,
    dim: usize,
    names: &[&str],
    base: &std::path::Path,
    p: &mut Problems,
) -> Vec<WallSpec> {
    let mut out = vec![];
    let Some(n) = m.get("walls") else { return out };
    let Some(items) = n.as_seq() else {
        p.node(n, "walls", format!("expected a list, found {}", n.kind()));
        return out;
    };
    for (k, it) in items.iter().enumerate() {
        let path = format!("walls[{k}]");
        let Some(mut x) = Map::open(it, &path, p) else {
            continue;
        };
        let kind = x.choice("type", &["plane", "cylinder", "mesh", "line"], true, p);
        let point = x.vector("point", dim, kind.is_some(), p).map(|v| pad3(&v));
        let shape = match kind {
            Some("plane") => {
                let normal = x.vector("normal", dim, true, p).map(|v| pad3(&v));
                if let Some(nv) = &normal {
                    if nv.iter().all(|c| *c == 0.0) {
                        p.node(it, &format!("{path}.normal"), "must not be zero");
                    }
                }
                point
                    .zip(normal)
                    .map(|(point, normal)| WallKind::Plane { point, normal })
            }
            Some("line") => {
                let normal = x.vector("normal", dim, true, p).map(|v| pad3(&v));
                if let Some(nv) = &normal
                    && nv.iter().all(|c| *c == 0.0)
                {
                    p.node(it, &format!("{path}.normal"), "must not be zero");
                }
                let control = match x.get("control") {
                    Some(cn) => read_line_control(cn, &format!("{path}.control"), p),
                    None => {
                        p.node(
                            it,
                            &format!("{path}.control"),
                            "missing required key ({velocity: V} or {stress: S})",
                        );
                        None
                    }
                };
                if let (Some(nv), Some(LineControl::Stress { .. })) = (&normal, &control) {
                    let axis = nv.iter().filter(|c| **c != 0.0).count() == 1;
                    if !axis {
                        p.node(
                            it,
                            &format!("{path}.normal"),
                            "a stress-controlled line needs a normal along an axis (the stress acts on the particles' extent across it)",
                        );
                    }
                }
                point
                    .zip(normal.zip(control))
                    .map(|(point, (normal, control))| WallKind::Line {
                        point,
                        normal,
                        control,
                    })
            }
            Some("cylinder") => {
                // the axis is needed in 3D; in 2D the cylinder is the circle about `point`
                let axis = x
                    .vector("axis", 3, dim == 3, p)
                    .unwrap_or(vec![0.0, 0.0, 1.0]);
                if axis.iter().all(|c| *c == 0.0) {
                    p.node(it, &format!("{path}.axis"), "must not be zero");
                }
                let radius = x.positive("radius", p);
                point.zip(radius).map(|(point, radius)| WallKind::Cylinder {
                    point,
                    axis: pad3(&axis),
                    radius,
                })
            }
            Some("mesh") => {
                if dim != 3 {
                    p.node(
                        it,
                        &format!("{path}.type"),
                        "a mesh wall needs dimension: 3",
                    );
                }
                let file = x.str("file", p).map(str::to_string);
                let mesh = file.as_ref().and_then(|f| {
                    let at = base.join(f);
                    match read_stl(&at) {
                        Ok(m) => Some(MeshData(std::sync::Arc::new(m))),
                        Err(e) => {
                            let n = x.get("file").unwrap_or(it);
                            p.node(n, &format!("{path}.file"), e);
                            None
                        }
                    }
                });
                point
                    .zip(file.zip(mesh))
                    .map(|(point, (file, mesh))| WallKind::Mesh { point, file, mesh })
            }
            _ => None,
        };
        let ContactOverrides {
            friction,
            restitution,
            kn,
            kt,
        } = read_overrides(&mut x, p);
        let material = x
            .get("material")
            .and_then(|mn| material_ref(mn, &format!("{path}.material"), names, p));
        let angular_velocity = x.f64_opt("angular_velocity", p).unwrap_or(0.0);
        let default_axis = match &shape {
            Some(WallKind::Cylinder { axis, .. }) if dim == 3 => *axis,
            _ => [0.0, 0.0, 1.0],
        };
        let rotation_axis = x
            .vector("rotation_axis", 3, false, p)
            .map(|v| pad3(&v))
            .unwrap_or(default_axis);
        let velocity = x
            .vector("velocity", dim, false, p)
            .map(|v| pad3(&v))
            .unwrap_or([0.0; 3]);
        x.finish(p);
        if let Some(kind) = shape {
            out.push(WallSpec {
                kind,
                friction,
                restitution,
                kn,
                kt,
                material,
                angular_velocity,
                rotation_axis,
                velocity,
                line: it.line,
            });
        }
    }
    out
}
