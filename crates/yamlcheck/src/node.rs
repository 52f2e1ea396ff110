//! YAML nodes with source positions (line, column) as parsed by serde-saphyr.
use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_saphyr::Spanned;
use std::fmt;

/// A YAML value with the position (1-based line and column) it was written at.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    pub value: Value,
    pub line: usize,
    pub col: usize,
}

/// A mapping key with its position.
#[derive(Clone, Debug, PartialEq)]
pub struct Key {
    pub name: String,
    pub line: usize,
    pub col: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Null,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Seq(Vec<Node>),
    /// Entries in document order.
    Map(Vec<(Key, Node)>),
}

impl Node {
    /// What the node is, for "expected …, found …" messages. A boolean says
    /// how it may have come about: the parser reads `yes`, `no`, `on`,
    /// `off`, `y` and `n` as booleans (YAML 1.1), so a text meant as such
    /// must be quoted.
    pub fn found(&self) -> String {
        match &self.value {
            Value::Bool(b) => format!(
                "a boolean ({b}; `yes`, `no`, `on`, `off`, `y` and `n` read as booleans: quote a text, e.g. \"no\")"
            ),
            _ => self.kind().to_string(),
        }
    }
    pub fn kind(&self) -> &'static str {
        match self.value {
            Value::Null => "null",
            Value::Bool(_) => "a boolean",
            Value::Int(_) => "an integer",
            Value::Float(_) => "a number",
            Value::Str(_) => "a string",
            Value::Seq(_) => "a list",
            Value::Map(_) => "a mapping",
        }
    }
    pub fn as_f64(&self) -> Option<f64> {
        match self.value {
            Value::Int(i) => Some(i as f64),
            Value::Float(f) => Some(f),
            _ => None,
        }
    }
    pub fn as_str(&self) -> Option<&str> {
        match &self.value {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }
    pub fn as_seq(&self) -> Option<&[Node]> {
        match &self.value {
            Value::Seq(s) => Some(s),
            _ => None,
        }
    }
    pub fn as_map(&self) -> Option<&[(Key, Node)]> {
        match &self.value {
            Value::Map(m) => Some(m),
            _ => None,
        }
    }
    /// Scalar text as written back (for canonical parameter strings).
    pub fn scalar_text(&self) -> Option<String> {
        match &self.value {
            Value::Null => Some("null".into()),
            Value::Bool(b) => Some(b.to_string()),
            Value::Int(i) => Some(i.to_string()),
            Value::Float(f) => Some(format!("{f:?}")),
            Value::Str(s) => Some(s.clone()),
            _ => None,
        }
    }
}

/// The raw tree as serde sees it; every child is wrapped in `Spanned`.
enum Raw {
    Null,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Seq(Vec<Spanned<Raw>>),
    Map(Vec<(Spanned<Raw>, Spanned<Raw>)>),
}

impl<'de> Deserialize<'de> for Raw {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Raw;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("any YAML value")
            }
            fn visit_unit<E>(self) -> Result<Raw, E> {
                Ok(Raw::Null)
            }
            fn visit_none<E>(self) -> Result<Raw, E> {
                Ok(Raw::Null)
            }
            fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Raw, D::Error> {
                Raw::deserialize(d)
            }
            fn visit_bool<E>(self, b: bool) -> Result<Raw, E> {
                Ok(Raw::Bool(b))
            }
            fn visit_i64<E>(self, i: i64) -> Result<Raw, E> {
                Ok(Raw::Int(i))
            }
            fn visit_u64<E: de::Error>(self, u: u64) -> Result<Raw, E> {
                i64::try_from(u).map(Raw::Int).or(Ok(Raw::Float(u as f64)))
            }
            fn visit_f64<E>(self, f: f64) -> Result<Raw, E> {
                Ok(Raw::Float(f))
            }
            fn visit_str<E>(self, s: &str) -> Result<Raw, E> {
                Ok(Raw::Str(s.to_string()))
            }
            fn visit_string<E>(self, s: String) -> Result<Raw, E> {
                Ok(Raw::Str(s))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<Raw, A::Error> {
                let mut v = vec![];
                while let Some(x) = a.next_element::<Spanned<Raw>>()? {
                    v.push(x);
                }
                Ok(Raw::Seq(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<Raw, A::Error> {
                let mut v = vec![];
                while let Some((k, x)) = a.next_entry::<Spanned<Raw>, Spanned<Raw>>()? {
                    v.push((k, x));
                }
                Ok(Raw::Map(v))
            }
        }
        d.deserialize_any(V)
    }
}

fn convert(s: Spanned<Raw>) -> Node {
    let (line, col) = (s.referenced.line() as usize, s.referenced.column() as usize);
    let value = match s.value {
        Raw::Null => Value::Null,
        Raw::Bool(b) => Value::Bool(b),
        Raw::Int(i) => Value::Int(i),
        Raw::Float(f) => Value::Float(f),
        Raw::Str(x) => Value::Str(x),
        Raw::Seq(v) => Value::Seq(v.into_iter().map(convert).collect()),
        Raw::Map(v) => Value::Map(
            v.into_iter()
                .map(|(k, x)| {
                    let kn = convert(k);
                    let name = kn.scalar_text().unwrap_or_else(|| "<complex key>".into());
                    (
                        Key {
                            name,
                            line: kn.line,
                            col: kn.col,
                        },
                        convert(x),
                    )
                })
                .collect(),
        ),
    };
    Node { value, line, col }
}

/// Parse YAML text. On a syntax error returns (line, column, message).
pub fn parse(text: &str) -> Result<Node, (usize, usize, String)> {
    match serde_saphyr::from_str::<Spanned<Raw>>(text) {
        Ok(s) => Ok(convert(s)),
        Err(e) => {
            let (line, col) = e
                .location()
                .map(|l| (l.line() as usize, l.column() as usize))
                .unwrap_or((1, 1));
            // first line of the message only (serde-saphyr adds a source snippet)
            let msg = e.to_string();
            let first = msg
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("syntax error")
                .trim()
                .to_string();
            Err((line, col, first))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_of_values_and_keys() {
        let n = parse("a: 1\nb:\n  c: [1.5, x]\n  d: true\n").unwrap();
        let m = n.as_map().unwrap();
        assert_eq!(m[0].0.name, "a");
        assert_eq!((m[0].0.line, m[0].1.line), (1, 1));
        let b = m[1].1.as_map().unwrap();
        assert_eq!(b[0].0.name, "c");
        assert_eq!(b[0].0.line, 3);
        let c = b[0].1.as_seq().unwrap();
        assert_eq!(c[0].as_f64(), Some(1.5));
        assert_eq!(c[1].as_str(), Some("x"));
        assert_eq!(b[1].1.value, Value::Bool(true));
        assert_eq!(b[1].0.line, 4);
    }

    #[test]
    fn syntax_error_has_a_position() {
        let (line, _col, msg) = parse("a: [1, 2\nb: 3\n").unwrap_err();
        assert!(line >= 1 && !msg.is_empty(), "{line} {msg}");
    }
}
