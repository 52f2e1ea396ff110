//! `pipeline.yaml` and the experiment files it names, checked as a whole:
//! every problem in every file is reported at once (file:line:col, key).

use crate::stage::{Param, Params, Study};
use contract::{ParamDecl, StudyDecl};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use yamlcheck::{Map, Node, Problems, Value};

/// Grid of an experiment: a cartesian product of lists, zipped lists and replicates.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Grid {
    /// Varied together, one value of each per point (all the same length).
    pub zip: Vec<(String, Vec<Param>)>,
    /// Every combination.
    pub cartesian: Vec<(String, Vec<Param>)>,
    /// Replicates of every point (seeds `seed`, `seed + 1`, …).
    pub replicates: u64,
    /// Or, with `zip`, one count per zipped point (`replicates: [2, 2, 1]`):
    /// a costly point can run fewer seeds than the cheap ones.
    pub replicates_per_zip: Option<Vec<u64>>,
    pub seed: u64,
}

impl Grid {
    /// Replicates of zipped point `z` (every point when there is no zip).
    pub fn replicates_of(&self, z: usize) -> u64 {
        self.replicates_per_zip
            .as_ref()
            .and_then(|r| r.get(z).copied())
            .unwrap_or(self.replicates)
    }
    /// The most replicates of any point: task ids carry `rep=` when it is > 1.
    pub fn max_replicates(&self) -> u64 {
        self.replicates_per_zip
            .as_ref()
            .and_then(|r| r.iter().copied().max())
            .unwrap_or(self.replicates)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    pub set: Params,
    pub grid: Option<Grid>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    pub name: String,
    pub file: PathBuf,
    pub study: String,
    pub description: String,
    /// The study's parameters at their defaults, overridden by the
    /// experiment's `parameters:` (each checked against its declaration).
    pub params: Params,
    pub grid: Grid,
    pub profiles: BTreeMap<String, Profile>,
    pub stages: Vec<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PipelineSpec {
    pub file: PathBuf,
    pub root: PathBuf,
    pub experiments: Vec<Experiment>,
    pub profiles: Vec<String>,
    pub default_profile: String,
    pub report: Option<PathBuf>,
    /// The `executor:` block (how `--executor slurm` submits).
    pub executor: crate::slurm::ExecutorConfig,
}

/// Spec errors: every problem of every file.
#[derive(Debug, thiserror::Error)]
#[error("{}", .0.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("\n"))]
pub struct SpecError(pub Vec<Problems>);

impl SpecError {
    pub fn count(&self) -> usize {
        self.0.iter().map(|p| p.len()).sum()
    }
}

/// An experiment name is one path component of `results/<name>/` and the
/// first part of its task ids: letters, digits, `_`, `-` and `.`, starting
/// with a letter or digit (so no `/`, `..`, absolute path or hidden name can
/// publish outside `results/` or into another experiment's directory).
fn plain_name(name: &str) -> Result<(), String> {
    let ok_char = |c: char| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.');
    if name.starts_with(|c: char| c.is_ascii_alphanumeric()) && name.chars().all(ok_char) {
        Ok(())
    } else {
        Err(format!(
            "`{name}` is not a plain name: use letters, digits, `_`, `-` and `.`, starting with a letter or digit (it names results/<name>/ and the task ids)"
        ))
    }
}

/// The report directory must lie inside the workspace and be its own: a
/// relative path without `..`, not the workspace itself, not under `.repro/`
/// or `results/` (the report step removes stale figures from its directory).
fn workspace_dir(dir: &str) -> Result<(), String> {
    use std::path::Component;
    let path = Path::new(dir);
    let parts: Vec<Component> = path
        .components()
        .filter(|c| *c != Component::CurDir)
        .collect();
    let why = if path.is_absolute() || parts.iter().any(|c| !matches!(c, Component::Normal(_))) {
        "must be a relative path inside the workspace (no absolute path, no `..`)"
    } else if parts.is_empty() {
        "must be a directory of its own, not the workspace itself"
    } else if matches!(parts[0], Component::Normal(s) if s == ".repro" || s == "results") {
        "must not be inside `.repro/` or `results/`"
    } else {
        return Ok(());
    };
    Err(format!("`{dir}` {why}"))
}

fn param_of(n: &Node) -> Option<Param> {
    match &n.value {
        Value::Int(i) => Some(Param::Int(*i)),
        Value::Float(f) => Some(Param::Float(*f)),
        Value::Str(s) => Some(Param::Str(s.clone())),
        Value::Bool(b) => Some(Param::Bool(*b)),
        _ => None,
    }
}

fn read_text(path: &Path, p: &mut Problems, at: Option<(usize, usize, &str)>) -> Option<String> {
    match std::fs::read_to_string(path) {
        Ok(t) => Some(t),
        Err(e) => {
            let (l, c, k) = at.unwrap_or((1, 1, ""));
            p.at(l, c, k, format!("cannot read {}: {e}", path.display()));
            None
        }
    }
}

/// Load and check `pipeline.yaml` and every experiment it names against the
/// studies known to this binary.
pub fn load(file: &Path, studies: &[Box<dyn Study>]) -> Result<PipelineSpec, SpecError> {
    let root = file.parent().map(Path::to_path_buf).unwrap_or_default();
    let root = if root.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        root
    };
    let mut all = vec![];
    let mut p = Problems::new(file.display().to_string());
    let Some(text) = read_text(file, &mut p, None) else {
        return Err(SpecError(vec![p]));
    };
    let doc = match yamlcheck::parse(&text) {
        Ok(d) => d,
        Err((l, c, m)) => {
            p.at(l, c, "", format!("YAML syntax error: {m}"));
            return Err(SpecError(vec![p]));
        }
    };
    let mut experiments = vec![];
    let mut profiles = vec![
        "smoke".to_string(),
        "quick".to_string(),
        "paper".to_string(),
    ];
    let mut default_profile = "quick".to_string();
    let mut report = None;
    let mut executor_node = None;
    if let Some(mut m) = Map::open(&doc, "", &mut p) {
        executor_node = m.get("executor");
        if let Some(n) = m.get("profiles") {
            match n.as_seq() {
                Some(items) => {
                    profiles = vec![];
                    for (k, i) in items.iter().enumerate() {
                        match i.as_str() {
                            Some(s) if profiles.iter().any(|x| x == s) => p.node(
                                i,
                                &format!("profiles[{k}]"),
                                format!("profile `{s}` is listed twice"),
                            ),
                            Some(s) => profiles.push(s.to_string()),
                            None => p.node(i, &format!("profiles[{k}]"), "expected a profile name"),
                        }
                    }
                    if profiles.is_empty() {
                        p.node(n, "profiles", "no profiles: name at least one");
                    }
                }
                None => p.node(n, "profiles", "expected a list of profile names"),
            }
        }
        if let Some(d) = m.str_opt("default_profile", &mut p) {
            if !profiles.iter().any(|x| x == d) {
                let names: Vec<&str> = profiles.iter().map(|s| s.as_str()).collect();
                let hint = yamlcheck::did_you_mean(d, &names);
                p.node(
                    m.get("default_profile").unwrap(),
                    "default_profile",
                    format!(
                        "`{d}` is not one of the profiles ({}){hint}",
                        profiles.join(", ")
                    ),
                );
            }
            default_profile = d.to_string();
        }
        if let Some(r) = m.str_opt("report", &mut p) {
            match workspace_dir(r) {
                Ok(()) => report = Some(root.join(r)),
                Err(why) => p.node(m.get("report").unwrap(), "report", why),
            }
        }
        m.allow(&["settings"]);
        match m.get("experiments") {
            None => p.node(&doc, "experiments", "missing required key"),
            Some(n) => match n.as_seq() {
                None => p.node(n, "experiments", "expected a list of experiment files"),
                Some(items) => {
                    for (k, it) in items.iter().enumerate() {
                        let key = format!("experiments[{k}]");
                        let Some(rel) = it.as_str() else {
                            p.node(it, &key, "expected a file name");
                            continue;
                        };
                        let path = root.join(rel);
                        let Some(t) = read_text(&path, &mut p, Some((it.line, it.col, &key)))
                        else {
                            continue;
                        };
                        match load_experiment(&path, &t, studies, &profiles) {
                            Ok(e) => experiments.push(e),
                            Err(ep) => all.push(ep),
                        }
                    }
                }
            },
        }
        m.finish(&mut p);
    }
    let executor = match executor_node {
        Some(n) => {
            let mut kinds: Vec<&str> = experiments
                .iter()
                .flat_map(|e| e.stages.iter().map(String::as_str))
                .collect();
            kinds.sort();
            kinds.dedup();
            crate::slurm::config::parse(n, &kinds, &mut p)
        }
        None => Default::default(),
    };
    let mut names: BTreeMap<String, PathBuf> = BTreeMap::new();
    for e in &experiments {
        if let Some(prev) = names.insert(e.name.clone(), e.file.clone()) {
            p.at(
                1,
                1,
                "experiments",
                format!(
                    "experiment name `{}` used by {} and {}",
                    e.name,
                    prev.display(),
                    e.file.display()
                ),
            );
        }
    }
    if !p.is_empty() {
        all.insert(0, p);
    }
    if !all.is_empty() {
        return Err(SpecError(all));
    }
    Ok(PipelineSpec {
        file: file.to_path_buf(),
        root,
        experiments,
        profiles,
        default_profile,
        report,
        executor,
    })
}

/// More grid points than this in one experiment is taken for a mistake
/// (seen: `replicates: 1000000`, 6,000,008 tasks); a cluster-sized study
/// splits into experiments.
pub const MAX_GRID_POINTS: usize = 200_000;

fn read_grid(n: &Node, path: &str, study: Option<&StudyDecl>, p: &mut Problems) -> Grid {
    let mut g = Grid {
        replicates: 1,
        ..Default::default()
    };
    let Some(mut m) = Map::open(n, path, p) else {
        return g;
    };
    if m.entries().is_empty() {
        p.node(
            n,
            path,
            "empty grid: give `cartesian`, `zip` or `replicates` (or leave `grid` out)",
        );
    }
    let read_lists =
        |key: &'static str, m: &mut Map, p: &mut Problems| -> Vec<(String, Vec<Param>)> {
            let mut out = vec![];
            let Some(ln) = m.get(key) else { return out };
            let Some(lm) = Map::open(ln, &format!("{path}.{key}"), p) else {
                return out;
            };
            for (k, v) in lm.entries() {
                let kp = format!("{path}.{key}.{}", k.name);
                let Ok(decl) = declared(study, &k.name, k.line, k.col, &kp, p) else {
                    continue;
                };
                let Some(items) = v.as_seq() else {
                    p.node(
                        v,
                        &kp,
                        format!("expected a list of values, found {}", v.kind()),
                    );
                    continue;
                };
                if items.is_empty() {
                    p.node(v, &kp, "empty list");
                }
                let mut vals = vec![];
                // (a set, not a scan: a cluster-sized list has 10⁵ values)
                let mut seen = std::collections::BTreeSet::new();
                for (i, it) in items.iter().enumerate() {
                    if let Some(x) = checked_value(decl, it, &format!("{kp}[{i}]"), p) {
                        if key == "cartesian" && !seen.insert(x.canonical()) {
                            p.node(
                                it,
                                &format!("{kp}[{i}]"),
                                format!(
                                    "{} is listed twice (two tasks would share an id)",
                                    x.canonical()
                                ),
                            );
                        }
                        vals.push(x);
                    }
                }
                if out.iter().any(|(n, _): &(String, Vec<Param>)| *n == k.name) {
                    p.at(k.line, k.col, &kp, "parameter listed twice");
                }
                out.push((k.name.clone(), vals));
            }
            out
        };
    g.cartesian = read_lists("cartesian", &mut m, p);
    g.zip = read_lists("zip", &mut m, p);
    if let Some(first) = g.zip.first() {
        for (name, vals) in &g.zip {
            if vals.len() != first.1.len() {
                p.node(
                    m.get("zip").unwrap(),
                    &format!("{path}.zip.{name}"),
                    format!(
                        "zipped lists must have the same length ({} has {}, {} has {})",
                        first.0,
                        first.1.len(),
                        name,
                        vals.len()
                    ),
                );
            }
        }
    }
    // zipped points must differ (two equal points would give two tasks one id)
    let nzip = g.zip.first().map_or(0, |z| z.1.len());
    if g.zip.iter().all(|(_, v)| v.len() == nzip) {
        let point =
            |i: usize| -> Vec<String> { g.zip.iter().map(|(_, v)| v[i].canonical()).collect() };
        let mut first_of: BTreeMap<Vec<String>, usize> = BTreeMap::new();
        for i in 0..nzip {
            let pt = point(i);
            let earlier = first_of.get(&pt).copied();
            first_of.entry(pt).or_insert(i);
            if let Some(j) = earlier {
                p.node(
                    m.get("zip").unwrap_or(n),
                    &format!("{path}.zip"),
                    format!(
                        "points {j} and {i} are equal ({}): two tasks would share an id",
                        point(i).join(", ")
                    ),
                );
            }
        }
    }
    for (name, _) in &g.zip {
        if g.cartesian.iter().any(|(c, _)| c == name) {
            p.node(
                n,
                &format!("{path}.zip.{name}"),
                "a parameter cannot be both zipped and cartesian",
            );
        }
    }
    match m.get("replicates") {
        None => g.replicates = 1,
        Some(r) if r.as_seq().is_some() => {
            let counts: Vec<Option<u64>> = r
                .as_seq()
                .unwrap_or_default()
                .iter()
                .map(|x| match x.value {
                    Value::Int(i) if i >= 1 => Some(i as u64),
                    _ => {
                        p.node(
                            x,
                            &format!("{path}.replicates"),
                            format!("expected an integer ≥ 1, found {}", x.kind()),
                        );
                        None
                    }
                })
                .collect();
            if g.zip.is_empty() {
                p.node(
                    r,
                    &format!("{path}.replicates"),
                    "a list of replicates gives one count per zipped point: this grid has no `zip`",
                );
            } else if counts.len() != nzip {
                p.node(
                    r,
                    &format!("{path}.replicates"),
                    format!(
                        "{} counts for {nzip} zipped points: give one per point (or one integer for all)",
                        counts.len()
                    ),
                );
            }
            if counts.iter().all(|c| c.is_some()) {
                g.replicates_per_zip = Some(counts.into_iter().flatten().collect());
            }
            g.replicates = 1;
        }
        Some(r) => match r.value {
            Value::Int(i) if i >= 1 => g.replicates = i as u64,
            _ => {
                p.node(
                    r,
                    &format!("{path}.replicates"),
                    format!(
                        "expected an integer ≥ 1 (or a list, one per zipped point), found {}",
                        r.kind()
                    ),
                );
                g.replicates = 1;
            }
        },
    }
    g.seed = m.u64_opt("seed", p).unwrap_or(0);
    let combos: f64 = g
        .cartesian
        .iter()
        .map(|(_, v)| v.len().max(1) as f64)
        .product();
    let reps: f64 = match &g.replicates_per_zip {
        Some(r) => r.iter().map(|&x| x as f64).sum(),
        None => g.zip.first().map_or(1, |z| z.1.len().max(1)) as f64 * g.replicates as f64,
    };
    let points = combos * reps;
    if points > MAX_GRID_POINTS as f64 {
        p.node(
            n,
            path,
            format!(
                "{points:.0} grid points (each one task per stage): above the limit of {MAX_GRID_POINTS}; check `replicates` and the lists"
            ),
        );
    }
    m.finish(p);
    g
}

/// The declaration of parameter `name` of `study`; an unknown name is a
/// problem (with a suggestion). `Ok(None)`: the study itself is unknown (that
/// is reported once, at `study:`), so values are taken unchecked.
fn declared(
    study: Option<&StudyDecl>,
    name: &str,
    line: usize,
    col: usize,
    path: &str,
    p: &mut Problems,
) -> Result<Option<&'static ParamDecl>, ()> {
    let Some(study) = study else {
        return Ok(None);
    };
    match study.param(name) {
        Some(d) => Ok(Some(d)),
        None => {
            let names: Vec<&str> = study.params.iter().map(|d| d.name).collect();
            let hint = yamlcheck::did_you_mean(name, &names);
            p.at(
                line,
                col,
                path,
                format!(
                    "unknown parameter of study `{}`{hint} (declared: {}; see `repro schema`)",
                    study.name,
                    names.join(", ")
                ),
            );
            Err(())
        }
    }
}

/// A scalar checked against its declaration (type, range, choices): the value
/// in the declared type, or a problem at the node.
fn checked_value(
    decl: Option<&ParamDecl>,
    n: &Node,
    path: &str,
    p: &mut Problems,
) -> Option<Param> {
    let Some(v) = param_of(n) else {
        p.node(n, path, format!("expected a scalar, found {}", n.kind()));
        return None;
    };
    // a string value becomes part of task ids and status lines: the
    // characters that separate them would let a value forge another id
    if let Param::Str(s) = &v {
        if s.chars()
            .any(|c| matches!(c, ',' | '=' | '/') || c.is_control())
        {
            p.node(
                n,
                path,
                format!(
                    "{s:?}: a text value may not hold `,`, `=`, `/` or control characters (they separate the parts of task ids)"
                ),
            );
            return None;
        }
    }
    let Some(decl) = decl else { return Some(v) };
    match decl.check(&v) {
        Ok(v) => Some(v),
        Err(msg) => {
            p.node(n, path, msg);
            None
        }
    }
}

fn load_experiment(
    path: &Path,
    text: &str,
    studies: &[Box<dyn Study>],
    profile_names: &[String],
) -> Result<Experiment, Problems> {
    let mut p = Problems::new(path.display().to_string());
    let doc = match yamlcheck::parse(text) {
        Ok(d) => d,
        Err((l, c, m)) => {
            p.at(l, c, "", format!("YAML syntax error: {m}"));
            return Err(p);
        }
    };
    let Some(mut m) = Map::open(&doc, "", &mut p) else {
        return Err(p);
    };
    let name = m.str("name", &mut p).unwrap_or("").to_string();
    if !name.is_empty() {
        if let Err(why) = plain_name(&name) {
            p.node(m.get("name").unwrap(), "name", why);
        }
    }
    let study_names: Vec<&str> = studies.iter().map(|s| s.name()).collect();
    let study = match m.str("study", &mut p) {
        Some(s) if study_names.contains(&s) => s.to_string(),
        Some(s) => {
            let hint = yamlcheck::did_you_mean(s, &study_names);
            p.node(
                m.get("study").unwrap(),
                "study",
                format!(
                    "unknown study `{s}` (known: {}){hint}",
                    study_names.join(", ")
                ),
            );
            String::new()
        }
        None => String::new(),
    };
    let description = m.str_opt("description", &mut p).unwrap_or("").to_string();
    let decl: Option<&'static StudyDecl> =
        studies.iter().find(|s| s.name() == study).map(|s| s.decl());
    let mut params: Params = decl
        .map(|d| {
            d.params
                .iter()
                .map(|x| (x.name.to_string(), x.default.value()))
                .collect()
        })
        .unwrap_or_default();
    // where each value was set (`parameters.x`, `profiles.quick.x`, `grid`,
    // `profiles.quick.grid`), for the problems of whole grid points
    let mut set_at: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    let study_at = m.get("study").map_or((1, 1), |n| (n.line, n.col));
    if let Some(n) = m.get("parameters") {
        if let Some(pm) = Map::open(n, "parameters", &mut p) {
            for (k, v) in pm.entries() {
                let kp = format!("parameters.{}", k.name);
                let Ok(d) = declared(decl, &k.name, k.line, k.col, &kp, &mut p) else {
                    continue;
                };
                if matches!(v.value, Value::Map(_)) {
                    p.node(
                        v,
                        &kp,
                        "parameters are declared by the study (type, unit, range: see `repro schema`); give the value only",
                    );
                    continue;
                }
                if let Some(x) = checked_value(d, v, &kp, &mut p) {
                    params.insert(k.name.clone(), x);
                    set_at.insert(kp.clone(), (v.line, v.col));
                }
            }
        }
    }
    let grid = match m.get("grid") {
        Some(n) => {
            set_at.insert("grid".into(), (n.line, n.col));
            read_grid(n, "grid", decl, &mut p)
        }
        None => Grid {
            replicates: 1,
            ..Default::default()
        },
    };
    let mut profiles = BTreeMap::new();
    if let Some(n) = m.get("profiles") {
        if let Some(pm) = Map::open(n, "profiles", &mut p) {
            let pnames: Vec<&str> = profile_names.iter().map(|s| s.as_str()).collect();
            for (k, v) in pm.entries() {
                let kp = format!("profiles.{}", k.name);
                if !pnames.contains(&k.name.as_str()) {
                    let hint = yamlcheck::did_you_mean(&k.name, &pnames);
                    p.at(
                        k.line,
                        k.col,
                        &kp,
                        format!(
                            "unknown profile{hint} (pipeline profiles: {})",
                            pnames.join(", ")
                        ),
                    );
                }
                let mut set = Params::new();
                let mut grid = None;
                if let Some(vm) = Map::open(v, &kp, &mut p) {
                    for (pk, pv) in vm.entries() {
                        if pk.name == "grid" {
                            set_at.insert(format!("{kp}.grid"), (pv.line, pv.col));
                            grid = Some(read_grid(pv, &format!("{kp}.grid"), decl, &mut p));
                            continue;
                        }
                        let path = format!("{kp}.{}", pk.name);
                        let Ok(d) = declared(decl, &pk.name, pk.line, pk.col, &path, &mut p) else {
                            continue;
                        };
                        if let Some(x) = checked_value(d, pv, &path, &mut p) {
                            set.insert(pk.name.clone(), x);
                            set_at.insert(path.clone(), (pv.line, pv.col));
                        }
                    }
                }
                profiles.insert(k.name.clone(), Profile { set, grid });
            }
        }
    }
    let study_impl = studies.iter().find(|s| s.name() == study);
    let known_stages: Vec<&'static str> = study_impl
        .map(|s| s.stages().into_iter().map(|(n, _)| n).collect())
        .unwrap_or_default();
    let stages = match m.get("stages") {
        None => known_stages.iter().map(|s| s.to_string()).collect(),
        Some(n) => match n.as_seq() {
            None => {
                p.node(n, "stages", "expected a list of stage names");
                vec![]
            }
            Some(items) => {
                let mut v: Vec<String> = vec![];
                if items.is_empty() {
                    p.node(n, "stages", "no stages: the experiment would run nothing (name at least one, or leave `stages` out for all)");
                }
                for (k, it) in items.iter().enumerate() {
                    match it.as_str() {
                        Some(s) if v.iter().any(|x| x == s) => p.node(
                            it,
                            &format!("stages[{k}]"),
                            format!("stage `{s}` is listed twice"),
                        ),
                        Some(s) if known_stages.contains(&s) || study_impl.is_none() => {
                            v.push(s.to_string())
                        }
                        Some(s) => {
                            let hint = yamlcheck::did_you_mean(s, &known_stages);
                            p.node(
                                it,
                                &format!("stages[{k}]"),
                                format!(
                                    "unknown stage `{s}` of study `{study}` (known: {}){hint}",
                                    known_stages.join(", ")
                                ),
                            );
                        }
                        None => p.node(it, &format!("stages[{k}]"), "expected a stage name"),
                    }
                }
                v
            }
        },
    };
    m.finish(&mut p);
    if let Some(s) = study_impl {
        if let Err(cycle) = crate::plan::stage_order(s.as_ref()) {
            p.at(
                1,
                1,
                "stages",
                format!("stage dependency cycle: {}", cycle.join(" -> ")),
            );
        }
    }
    if !p.is_empty() {
        return Err(p);
    }
    let e = Experiment {
        name,
        file: path.to_path_buf(),
        study,
        description,
        params,
        grid,
        profiles,
        stages,
    };
    if let Some(s) = study_impl {
        check_points(&e, s.as_ref(), profile_names, &set_at, study_at, &mut p);
    }
    if !p.is_empty() {
        return Err(p);
    }
    Ok(e)
}

/// The study's own check ([`Study::check`]) of every grid point of every
/// profile, each problem reported once, where the value it names was set:
/// the grid that varies it, the profile or `parameters:` that sets it, or
/// the `study:` line for a default.
fn check_points(
    e: &Experiment,
    study: &dyn Study,
    profile_names: &[String],
    set_at: &BTreeMap<String, (usize, usize)>,
    study_at: (usize, usize),
    p: &mut Problems,
) {
    let mut seen = std::collections::BTreeSet::new();
    for profile in profile_names {
        let (grid, base) = crate::plan::profile_grid(e, profile);
        let grid_key = if e.profiles.get(profile).is_some_and(|x| x.grid.is_some()) {
            format!("profiles.{profile}.grid")
        } else {
            "grid".to_string()
        };
        for (point, _) in crate::plan::points(e, &grid) {
            let params = crate::plan::point_params(&base, &point);
            for (key, message) in study.check(&params) {
                let varied = point.iter().any(|(k, _)| k == key);
                let profile_key = format!("profiles.{profile}.{key}");
                let base_key = format!("parameters.{key}");
                let (path, at) = if varied {
                    let label: Vec<String> = point
                        .iter()
                        .map(|(k, v)| format!("{k}={}", v.label()))
                        .collect();
                    (
                        format!(
                            "{grid_key}.{key} (point {}, profile {profile})",
                            label.join(",")
                        ),
                        set_at.get(&grid_key),
                    )
                } else if let Some(at) = set_at.get(&profile_key) {
                    (profile_key, Some(at))
                } else if let Some(at) = set_at.get(&base_key) {
                    (base_key, Some(at))
                } else {
                    (format!("parameters.{key} (the default)"), None)
                };
                if seen.insert((path.clone(), message.clone())) {
                    let (line, col) = at.copied().unwrap_or(study_at);
                    p.at(line, col, &path, message);
                }
            }
        }
    }
}
