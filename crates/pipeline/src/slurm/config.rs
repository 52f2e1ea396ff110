//! The `executor:` block of `pipeline.yaml`, checked with every problem at
//! once (file, line, key):
//!
//! ```yaml
//! executor:
//!   slurm:
//!     partition: compute          # sbatch --partition
//!     account: granular           # --account
//!     qos: normal                 # --qos
//!     sbatch: ["--constraint=avx2"]   # further sbatch options, as given
//!     setup: ["module load gcc"]  # shell lines run before repro in every job
//!     repro: /shared/bin/repro    # the repro the nodes run (default: this binary)
//!     array_throttle: 64          # at most this many tasks of one array run at once
//!     poll_seconds: [2, 60]       # squeue interval: first, and the most after backoff
//!     cancel_on_interrupt: true   # Ctrl-C / SIGTERM on the head cancels its jobs
//!     stages:                     # per stage kind (simulate, analyse, aggregate, ...)
//!       simulate: {cpus: 2, mem: 4G, time: "04:00:00"}
//! ```
//!
//! A stage kind without `time` gets one derived from its task's cost
//! estimate (see [`super::time_limit`]).

use yamlcheck::{Map, Node, Problems};

/// Resources of the jobs of one stage kind.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct StageResources {
    /// `--cpus-per-task`; the task runs with this many threads.
    pub cpus: Option<u64>,
    /// `--mem`, in Slurm's notation (`500M`, `4G`).
    pub mem: Option<String>,
    /// `--time`, in Slurm's notation (`MM`, `HH:MM:SS`, `D-HH:MM`, ...).
    pub time: Option<String>,
}

/// How the Slurm executor submits and watches jobs.
#[derive(Clone, Debug, PartialEq)]
pub struct SlurmConfig {
    pub partition: Option<String>,
    pub account: Option<String>,
    pub qos: Option<String>,
    pub sbatch: Vec<String>,
    pub setup: Vec<String>,
    pub repro: Option<String>,
    pub array_throttle: u64,
    /// First poll interval and the longest one after backoff, in seconds.
    pub poll_seconds: (f64, f64),
    pub cancel_on_interrupt: bool,
    /// Stage kind → resources (kinds not listed: one CPU, the cluster's
    /// default memory, a time from the cost estimate).
    pub stages: Vec<(String, StageResources)>,
}

impl Default for SlurmConfig {
    fn default() -> Self {
        SlurmConfig {
            partition: None,
            account: None,
            qos: None,
            sbatch: vec![],
            setup: vec![],
            repro: None,
            // CHOICE: a throttle that keeps one array from filling a shared
            // queue, high enough not to idle a small allocation
            array_throttle: 64,
            // CHOICE: Snakemake polls every 10 s by default (and users of
            // busy clusters ask for more): start at 2 s for short pipelines,
            // double while nothing changes, at most 60 s
            poll_seconds: (2.0, 60.0),
            cancel_on_interrupt: true,
            stages: vec![],
        }
    }
}

impl SlurmConfig {
    pub fn resources(&self, stage: &str) -> StageResources {
        self.stages
            .iter()
            .find(|(s, _)| s == stage)
            .map(|(_, r)| r.clone())
            .unwrap_or_default()
    }
}

/// The executors a pipeline can configure.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ExecutorConfig {
    pub slurm: Option<SlurmConfig>,
}

/// Slurm's `--time` formats: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`.
pub fn valid_time(s: &str) -> bool {
    let num = |x: &str| !x.is_empty() && x.bytes().all(|b| b.is_ascii_digit());
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, s),
    };
    if days.is_some_and(|d| !num(d)) {
        return false;
    }
    let parts: Vec<&str> = rest.split(':').collect();
    parts.iter().all(|p| num(p)) && (1..=3).contains(&parts.len())
}

/// Slurm's `--mem`: a whole number with an optional K, M, G or T suffix.
pub fn valid_mem(s: &str) -> bool {
    let digits = s.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    !digits.is_empty() && s.len() - digits.len() <= 1 && digits.bytes().all(|b| b.is_ascii_digit())
}

fn strings(n: &Node, path: &str, p: &mut Problems) -> Vec<String> {
    match n.as_seq() {
        Some(items) => items
            .iter()
            .enumerate()
            .filter_map(|(k, i)| match i.scalar_text() {
                Some(s) => Some(s),
                None => {
                    p.node(i, &format!("{path}[{k}]"), "expected a string");
                    None
                }
            })
            .collect(),
        None => {
            p.node(n, path, "expected a list of strings");
            vec![]
        }
    }
}

/// Read the `executor:` block; `stage_kinds` are the stage names the
/// pipeline's experiments use (a resource block for another name is a typo).
pub fn parse(node: &Node, stage_kinds: &[&str], p: &mut Problems) -> ExecutorConfig {
    let mut out = ExecutorConfig::default();
    let Some(mut m) = Map::open(node, "executor", p) else {
        return out;
    };
    if let Some(n) = m.get("slurm") {
        out.slurm = parse_slurm(n, stage_kinds, p);
    }
    m.finish(p);
    out
}

fn parse_slurm(node: &Node, stage_kinds: &[&str], p: &mut Problems) -> Option<SlurmConfig> {
    let mut m = Map::open(node, "executor.slurm", p)?;
    let mut c = SlurmConfig::default();
    let text =
        |m: &mut Map, key: &'static str, p: &mut Problems| m.str_opt(key, p).map(str::to_string);
    c.partition = text(&mut m, "partition", p);
    c.account = text(&mut m, "account", p);
    c.qos = text(&mut m, "qos", p);
    c.repro = text(&mut m, "repro", p);
    if let Some(n) = m.get("sbatch") {
        c.sbatch = strings(n, "executor.slurm.sbatch", p);
        for (k, o) in c.sbatch.iter().enumerate() {
            if !o.starts_with('-') {
                p.node(
                    &n.as_seq().unwrap()[k],
                    &format!("executor.slurm.sbatch[{k}]"),
                    format!("`{o}` is not an sbatch option (options start with `-`, e.g. `--constraint=avx2`)"),
                );
            }
        }
    }
    if let Some(n) = m.get("setup") {
        c.setup = strings(n, "executor.slurm.setup", p);
    }
    if let Some(t) = m.u64_opt("array_throttle", p) {
        if t == 0 {
            p.node(
                m.get("array_throttle").unwrap(),
                "executor.slurm.array_throttle",
                "must be at least 1",
            );
        } else {
            c.array_throttle = t;
        }
    }
    if let Some(n) = m.get("poll_seconds") {
        let v: Vec<f64> = n
            .as_seq()
            .map_or(vec![], |s| s.iter().filter_map(Node::as_f64).collect());
        match v[..] {
            [a, b] if a > 0.0 && b >= a && b <= 3600.0 => c.poll_seconds = (a, b),
            _ => p.node(
                n,
                "executor.slurm.poll_seconds",
                "expected [first, longest] seconds with 0 < first ≤ longest ≤ 3600",
            ),
        }
    }
    if let Some(b) = m.bool_opt("cancel_on_interrupt", p) {
        c.cancel_on_interrupt = b;
    }
    if let Some(n) = m.get("stages") {
        if let Some(sm) = Map::open(n, "executor.slurm.stages", p) {
            for (key, v) in sm.entries() {
                let path = format!("executor.slurm.stages.{}", key.name);
                if !stage_kinds.contains(&key.name.as_str()) {
                    p.at(
                        key.line,
                        key.col,
                        &path,
                        format!(
                            "no experiment of this pipeline has a stage `{}` (stages: {}){}",
                            key.name,
                            stage_kinds.join(", "),
                            yamlcheck::did_you_mean(&key.name, stage_kinds)
                        ),
                    );
                }
                let Some(mut r) = Map::open(v, &path, p) else {
                    continue;
                };
                let mut res = StageResources::default();
                if let Some(cpus) = r.u64_opt("cpus", p) {
                    if cpus == 0 {
                        p.node(
                            r.get("cpus").unwrap(),
                            &format!("{path}.cpus"),
                            "must be at least 1",
                        );
                    } else {
                        res.cpus = Some(cpus);
                    }
                }
                if let Some(n) = r.get("mem") {
                    match n.scalar_text() {
                        Some(s) if valid_mem(&s) => res.mem = Some(s),
                        _ => p.node(
                            n,
                            &format!("{path}.mem"),
                            format!(
                                "`{}` is not a Slurm memory size (e.g. 500M, 4G)",
                                n.scalar_text().unwrap_or_else(|| n.found())
                            ),
                        ),
                    }
                }
                if let Some(n) = r.get("time") {
                    match n.scalar_text() {
                        Some(s) if valid_time(&s) => res.time = Some(s),
                        _ => p.node(
                            n,
                            &format!("{path}.time"),
                            format!(
                                "`{}` is not a Slurm time limit (MM, HH:MM:SS or D-HH:MM:SS)",
                                n.scalar_text().unwrap_or_else(|| n.found())
                            ),
                        ),
                    }
                }
                r.finish(p);
                c.stages.push((key.name.clone(), res));
            }
        }
    }
    m.finish(p);
    Some(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slurm_formats() {
        for t in ["30", "10:00", "04:00:00", "2-00", "2-12:00", "1-00:00:00"] {
            assert!(valid_time(t), "{t}");
        }
        for t in ["", "1h", "1:2:3:4", "a-10", "-10", "10:"] {
            assert!(!valid_time(t), "{t}");
        }
        for m in ["500M", "4G", "1024", "2t"] {
            assert!(valid_mem(m), "{m}");
        }
        for m in ["", "4GB", "G", "1.5G", "-1G"] {
            assert!(!valid_mem(m), "{m}");
        }
    }

    #[test]
    fn every_problem_of_the_block_at_once() {
        let text = "slurm:\n  partion: x\n  array_throttle: 0\n  poll_seconds: [5, 1]\n  sbatch: [constraint=x]\n  stages:\n    simulat: {cpus: 0, mem: 4GB, time: 1h}\n";
        let doc = yamlcheck::parse(text).unwrap();
        let mut p = Problems::new("pipeline.yaml");
        let c = parse(&doc, &["simulate", "analyse"], &mut p);
        let all = p.to_string();
        for what in [
            "executor.slurm.partion",
            "array_throttle",
            "poll_seconds",
            "sbatch[0]",
            "did you mean `simulate`",
            ".cpus",
            "4GB",
            "`1h`",
        ] {
            assert!(all.contains(what), "{what} not in:\n{all}");
        }
        assert_eq!(p.len(), 8, "{all}");
        assert!(c.slurm.is_some());
    }

    #[test]
    fn a_full_block_reads_back() {
        let text = "slurm:\n  partition: debug\n  account: a\n  qos: q\n  sbatch: [--constraint=x]\n  setup: ['module load gcc']\n  repro: /bin/repro\n  array_throttle: 3\n  poll_seconds: [0.5, 4]\n  cancel_on_interrupt: false\n  stages:\n    simulate: {cpus: 2, mem: 4G, time: '01:00:00'}\n";
        let doc = yamlcheck::parse(text).unwrap();
        let mut p = Problems::new("pipeline.yaml");
        let c = parse(&doc, &["simulate"], &mut p).slurm.unwrap();
        assert!(p.is_empty(), "{p}");
        assert_eq!(c.partition.as_deref(), Some("debug"));
        assert_eq!(c.sbatch, vec!["--constraint=x"]);
        assert_eq!(c.setup, vec!["module load gcc"]);
        assert_eq!(c.array_throttle, 3);
        assert_eq!(c.poll_seconds, (0.5, 4.0));
        assert!(!c.cancel_on_interrupt);
        let r = c.resources("simulate");
        assert_eq!(
            (r.cpus, r.mem.as_deref(), r.time.as_deref()),
            (Some(2), Some("4G"), Some("01:00:00"))
        );
        assert_eq!(c.resources("analyse"), StageResources::default());
    }
}
