//! The checking reader: typed access to YAML maps that collects every problem with file:line:col, key path and "did you mean".
use crate::node::{Key, Node, Value};
use std::fmt;

/// One problem in an input file.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub file: String,
    pub line: usize,
    pub col: usize,
    /// Dotted key path (`walls[1].friction`); empty for the document itself.
    pub path: String,
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        if self.path.is_empty() {
            write!(
                f,
                "{}:{}:{}: {}",
                self.file, self.line, self.col, self.message
            )
        } else {
            write!(
                f,
                "{}:{}:{}: `{}`: {}",
                self.file, self.line, self.col, self.path, self.message
            )
        }
    }
}

/// Every problem found in one or more files.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Problems {
    pub file: String,
    pub list: Vec<Problem>,
}

impl fmt::Display for Problems {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        for (k, p) in self.list.iter().enumerate() {
            if k > 0 {
                writeln!(f)?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Problems {}

impl Problems {
    pub fn new(file: impl Into<String>) -> Self {
        Problems {
            file: file.into(),
            list: vec![],
        }
    }
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }
    pub fn len(&self) -> usize {
        self.list.len()
    }
    /// Record a problem at `line:col`.
    pub fn at(&mut self, line: usize, col: usize, path: &str, message: impl Into<String>) {
        self.list.push(Problem {
            file: self.file.clone(),
            line,
            col,
            path: path.to_string(),
            message: message.into(),
        });
    }
    pub fn node(&mut self, n: &Node, path: &str, message: impl Into<String>) {
        self.at(n.line, n.col, path, message);
    }
    pub fn extend(&mut self, other: Problems) {
        self.list.extend(other.list);
    }
    /// `Err(self)` when there are problems.
    pub fn into_result(self) -> Result<(), Problems> {
        if self.list.is_empty() {
            Ok(())
        } else {
            Err(self)
        }
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// Edit distance (for "did you mean").
fn levenshtein(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let c = if a[i - 1] == b[j - 1] { 0 } else { 1 };
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + c);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The closest candidate to `word`, if close enough to be a likely typo.
pub fn suggest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    candidates
        .iter()
        .map(|c| (levenshtein(&word.to_lowercase(), &c.to_lowercase()), *c))
        .filter(|(d, c)| *d <= (c.len().max(word.len()) / 3).max(2))
        .min()
        .map(|(_, c)| c)
}

/// `"; did you mean `x`?"` for a likely typo of one of `candidates`, else `""`.
pub fn did_you_mean(word: &str, candidates: &[&str]) -> String {
    suggest(word, candidates)
        .map(|c| format!("; did you mean `{c}`?"))
        .unwrap_or_default()
}

/// A mapping being read: remembers which keys were asked for, so that
/// [`Map::finish`] can report every unknown key with a suggestion.
pub struct Map<'n> {
    pub node: &'n Node,
    entries: &'n [(Key, Node)],
    pub path: String,
    known: Vec<&'static str>,
}

impl<'n> Map<'n> {
    /// Open `node` as a mapping (records a problem and returns `None` otherwise).
    pub fn open(node: &'n Node, path: &str, p: &mut Problems) -> Option<Map<'n>> {
        match &node.value {
            Value::Map(m) => {
                let mut seen: Vec<&str> = vec![];
                for (k, _) in m {
                    if seen.contains(&k.name.as_str()) {
                        p.at(k.line, k.col, &join(path, &k.name), "duplicate key");
                    }
                    seen.push(&k.name);
                }
                Some(Map {
                    node,
                    entries: m,
                    path: path.to_string(),
                    known: vec![],
                })
            }
            Value::Null => {
                static EMPTY: Vec<(Key, Node)> = Vec::new();
                Some(Map {
                    node,
                    entries: &EMPTY,
                    path: path.to_string(),
                    known: vec![],
                })
            }
            _ => {
                p.node(
                    node,
                    path,
                    format!("expected a mapping, found {}", node.kind()),
                );
                None
            }
        }
    }

    /// Declare keys that are valid here even if not read (for suggestions).
    pub fn allow(&mut self, keys: &[&'static str]) {
        self.known.extend_from_slice(keys);
    }

    pub fn path_of(&self, key: &str) -> String {
        join(&self.path, key)
    }

    /// The node of `key`, if present.
    pub fn get(&mut self, key: &'static str) -> Option<&'n Node> {
        if !self.known.contains(&key) {
            self.known.push(key);
        }
        self.entries
            .iter()
            .find(|(k, _)| k.name == key)
            .map(|(_, n)| n)
    }

    pub fn has(&self, key: &str) -> bool {
        self.entries.iter().any(|(k, _)| k.name == key)
    }

    /// The key entry (for positions of keys).
    pub fn key(&self, key: &str) -> Option<&'n Key> {
        self.entries
            .iter()
            .find(|(k, _)| k.name == key)
            .map(|(k, _)| k)
    }

    pub fn entries(&self) -> &'n [(Key, Node)] {
        self.entries
    }

    fn missing(&self, key: &str, p: &mut Problems) {
        p.node(self.node, &self.path_of(key), "missing required key");
    }

    /// Required number.
    pub fn f64(&mut self, key: &'static str, p: &mut Problems) -> Option<f64> {
        match self.get(key) {
            None => {
                self.missing(key, p);
                None
            }
            Some(n) => self.num(n, key, p),
        }
    }

    /// Optional number.
    pub fn f64_opt(&mut self, key: &'static str, p: &mut Problems) -> Option<f64> {
        let n = self.get(key)?;
        if matches!(n.value, Value::Null) {
            return None;
        }
        self.num(n, key, p)
    }

    fn num(&self, n: &Node, key: &str, p: &mut Problems) -> Option<f64> {
        match n.as_f64() {
            Some(v) => Some(v),
            None => {
                let extra = match n.as_str() {
                    Some(s) => format!(" (\"{s}\")"),
                    None => String::new(),
                };
                p.node(
                    n,
                    &self.path_of(key),
                    format!("expected a number, found {}{extra}", n.found()),
                );
                None
            }
        }
    }

    /// Required positive number (> 0).
    pub fn positive(&mut self, key: &'static str, p: &mut Problems) -> Option<f64> {
        let v = self.f64(key, p)?;
        self.check(key, v, v > 0.0 && v.is_finite(), "must be positive", p)
    }

    /// Optional number in [lo, hi].
    pub fn f64_in(&mut self, key: &'static str, lo: f64, hi: f64, p: &mut Problems) -> Option<f64> {
        let v = self.f64_opt(key, p)?;
        self.check(
            key,
            v,
            v >= lo && v <= hi,
            &format!("must be in [{lo}, {hi}]"),
            p,
        )
    }

    /// Record a range problem at `key` if `ok` is false.
    pub fn check(&self, key: &str, v: f64, ok: bool, what: &str, p: &mut Problems) -> Option<f64> {
        if ok {
            Some(v)
        } else {
            let n = self
                .entries
                .iter()
                .find(|(k, _)| k.name == key)
                .map(|(_, n)| n)
                .unwrap_or(self.node);
            p.node(n, &self.path_of(key), format!("{what} (got {v})"));
            None
        }
    }

    /// Optional non-negative integer.
    pub fn u64_opt(&mut self, key: &'static str, p: &mut Problems) -> Option<u64> {
        let n = self.get(key)?;
        match n.value {
            Value::Int(i) if i >= 0 => Some(i as u64),
            _ => {
                p.node(
                    n,
                    &self.path_of(key),
                    format!("expected a non-negative integer, found {}", n.found()),
                );
                None
            }
        }
    }

    pub fn u64(&mut self, key: &'static str, p: &mut Problems) -> Option<u64> {
        if !self.has(key) {
            self.missing(key, p);
            return None;
        }
        self.u64_opt(key, p)
    }

    pub fn bool_opt(&mut self, key: &'static str, p: &mut Problems) -> Option<bool> {
        let n = self.get(key)?;
        match n.value {
            Value::Bool(b) => Some(b),
            _ => {
                p.node(
                    n,
                    &self.path_of(key),
                    format!("expected true or false, found {}", n.found()),
                );
                None
            }
        }
    }

    pub fn str_opt(&mut self, key: &'static str, p: &mut Problems) -> Option<&'n str> {
        let n = self.get(key)?;
        match n.as_str() {
            Some(s) => Some(s),
            None => {
                p.node(
                    n,
                    &self.path_of(key),
                    format!("expected a string, found {}", n.found()),
                );
                None
            }
        }
    }

    pub fn str(&mut self, key: &'static str, p: &mut Problems) -> Option<&'n str> {
        if !self.has(key) {
            self.missing(key, p);
            return None;
        }
        self.str_opt(key, p)
    }

    /// One of `choices` (reports a suggestion for a near miss).
    pub fn choice(
        &mut self,
        key: &'static str,
        choices: &[&'static str],
        required: bool,
        p: &mut Problems,
    ) -> Option<&'static str> {
        let s = if required {
            self.str(key, p)?
        } else {
            self.str_opt(key, p)?
        };
        match choices.iter().find(|c| **c == s) {
            Some(c) => Some(c),
            None => {
                let n = self.get(key).unwrap();
                let hint = did_you_mean(s, choices);
                p.node(
                    n,
                    &self.path_of(key),
                    format!(
                        "unknown value `{s}`, expected one of {}{hint}",
                        choices.join(", ")
                    ),
                );
                None
            }
        }
    }

    /// A list of exactly `len` numbers (a vector), required or optional.
    pub fn vector(
        &mut self,
        key: &'static str,
        len: usize,
        required: bool,
        p: &mut Problems,
    ) -> Option<Vec<f64>> {
        let Some(n) = self.get(key) else {
            if required {
                self.missing(key, p);
            }
            return None;
        };
        let path = self.path_of(key);
        let Some(items) = n.as_seq() else {
            p.node(
                n,
                &path,
                format!("expected a list of {len} numbers, found {}", n.found()),
            );
            return None;
        };
        if items.len() != len {
            p.node(
                n,
                &path,
                format!("expected {len} components, found {}", items.len()),
            );
            return None;
        }
        let mut out = Vec::with_capacity(len);
        for (k, it) in items.iter().enumerate() {
            match it.as_f64() {
                Some(v) => out.push(v),
                None => {
                    p.node(
                        it,
                        &format!("{path}[{k}]"),
                        format!("expected a number, found {}", it.kind()),
                    );
                    return None;
                }
            }
        }
        Some(out)
    }

    /// Report keys that were never asked for (nor allowed).
    pub fn finish(self, p: &mut Problems) {
        for (k, _) in self.entries {
            if !self.known.contains(&k.name.as_str()) {
                let hint = did_you_mean(&k.name, &self.known);
                let mut allowed = self.known.clone();
                allowed.sort_unstable();
                p.at(
                    k.line,
                    k.col,
                    &join(&self.path, &k.name),
                    format!("unknown key{hint} (allowed here: {})", allowed.join(", ")),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse;

    #[test]
    fn collects_every_problem_with_positions() {
        let text = "dt: fast\nradius: -1.0\nfrcition: 0.5\nfriction: 0.3\nv: [1, 2]\n";
        let root = parse(text).unwrap();
        let mut p = Problems::new("s.yaml");
        let mut m = Map::open(&root, "", &mut p).unwrap();
        let _ = m.f64("dt", &mut p);
        let _ = m.positive("radius", &mut p);
        let _ = m.f64_opt("friction", &mut p);
        let _ = m.vector("v", 3, true, &mut p);
        let _ = m.f64("duration", &mut p);
        m.finish(&mut p);
        let s = p.to_string();
        assert_eq!(p.len(), 5, "{s}");
        assert!(
            s.contains("s.yaml:1:5: `dt`: expected a number, found a string (\"fast\")"),
            "{s}"
        );
        assert!(
            s.contains("s.yaml:2:9: `radius`: must be positive (got -1)"),
            "{s}"
        );
        assert!(
            s.contains("s.yaml:3:1: `frcition`: unknown key; did you mean `friction`?"),
            "{s}"
        );
        assert!(s.contains("`v`: expected 3 components, found 2"), "{s}");
        assert!(s.contains("`duration`: missing required key"), "{s}");
    }

    #[test]
    fn yaml_1_1_booleans_are_named_where_a_string_or_number_is_expected() {
        let root = parse("name: no\ncount: on\nvtk: yes\nquoted: \"no\"\n").unwrap();
        let mut p = Problems::new("s.yaml");
        let mut m = Map::open(&root, "", &mut p).unwrap();
        assert_eq!(m.str_opt("name", &mut p), None);
        let _ = m.u64_opt("count", &mut p);
        // where a boolean is expected, `yes` is one
        assert_eq!(m.bool_opt("vtk", &mut p), Some(true));
        assert_eq!(m.str_opt("quoted", &mut p), Some("no"));
        m.finish(&mut p);
        let s = p.to_string();
        assert_eq!(p.len(), 2, "{s}");
        assert!(
            s.contains("s.yaml:1:7: `name`: expected a string, found a boolean (false; `yes`, `no`, `on`, `off`, `y` and `n` read as booleans: quote a text, e.g. \"no\")"),
            "{s}"
        );
        assert!(
            s.contains(
                "s.yaml:2:8: `count`: expected a non-negative integer, found a boolean (true;"
            ),
            "{s}"
        );
    }

    #[test]
    fn suggestions() {
        assert_eq!(
            suggest("fricton", &["friction", "restitution"]),
            Some("friction")
        );
        assert_eq!(suggest("zzz", &["friction", "restitution"]), None);
    }
}
