//! Parameters: values, declarations, load-time checks and typed reading.
//!
//! A study declares each parameter once with [`ParamDecl`] (inside
//! [`parameters!`](crate::parameters)); the experiment loader checks every value
//! of an experiment file (base, grid, profiles) against it with
//! [`ParamDecl::check`], so a stage reads a typed struct and never meets an
//! ill-typed or out-of-range value at run time.

use std::collections::BTreeMap;

/// A parameter value, with a canonical text form that enters cache keys.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Int(i64),
    Float(f64),
    Str(String),
    Bool(bool),
}

/// Parameters of one task, sorted by name.
pub type Params = BTreeMap<String, Value>;

impl Value {
    /// Exact, canonical text: integers in decimal, floats in Rust's shortest
    /// round-trip form (`1.0`, `0.3`, `1e-5`), strings as written.
    pub fn canonical(&self) -> String {
        match self {
            Value::Int(i) => i.to_string(),
            Value::Float(f) => format!("{f:?}"),
            Value::Str(s) => s.clone(),
            Value::Bool(b) => b.to_string(),
        }
    }
    /// Readable text for task ids: floats with at least two decimals
    /// (`1.00`, `0.25`, `0.125`), exact whenever the float needs more.
    pub fn label(&self) -> String {
        match self {
            Value::Float(f) => {
                let two = format!("{f:.2}");
                if two.parse::<f64>() == Ok(*f) {
                    two
                } else {
                    format!("{f:?}")
                }
            }
            other => other.canonical(),
        }
    }
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        }
    }
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }
    fn kind(&self) -> &'static str {
        match self {
            Value::Int(_) => "an integer",
            Value::Float(_) => "a float",
            Value::Str(_) => "a string",
            Value::Bool(_) => "a boolean",
        }
    }
}

/// The type of a declared parameter.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ParamType {
    Int,
    Float,
    Str,
    Bool,
}

impl ParamType {
    pub fn as_str(&self) -> &'static str {
        match self {
            ParamType::Int => "integer",
            ParamType::Float => "float",
            ParamType::Str => "string",
            ParamType::Bool => "boolean",
        }
    }
}

/// Where a parameter's default comes from.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    /// The source paper's value (or a quantity the paper fixes).
    Paper,
    /// A CHOICE of ours (spec): the paper is silent or we deviate; reported
    /// beside every result it affects.
    Choice,
}

/// A default value in a declaration (const-constructible).
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum DefaultValue {
    Int(i64),
    Float(f64),
    Str(&'static str),
    Bool(bool),
}

impl DefaultValue {
    pub fn value(&self) -> Value {
        match *self {
            DefaultValue::Int(i) => Value::Int(i),
            DefaultValue::Float(f) => Value::Float(f),
            DefaultValue::Str(s) => Value::Str(s.to_string()),
            DefaultValue::Bool(b) => Value::Bool(b),
        }
    }
    pub fn ty(&self) -> ParamType {
        match self {
            DefaultValue::Int(_) => ParamType::Int,
            DefaultValue::Float(_) => ParamType::Float,
            DefaultValue::Str(_) => ParamType::Str,
            DefaultValue::Bool(_) => ParamType::Bool,
        }
    }
}

/// One declared parameter of a study. Its type is the type of its default.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ParamDecl {
    pub name: &'static str,
    pub default: DefaultValue,
    pub unit: &'static str,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// Allowed values of a string parameter (empty: any).
    pub choices: &'static [&'static str],
    pub origin: Origin,
    pub description: &'static str,
}

/// An integer parameter with this default (a paper value until marked otherwise).
pub const fn int(default: i64) -> ParamDecl {
    ParamDecl::new(DefaultValue::Int(default))
}
/// A float parameter with this default.
pub const fn float(default: f64) -> ParamDecl {
    ParamDecl::new(DefaultValue::Float(default))
}
/// A string parameter with this default.
pub const fn string(default: &'static str) -> ParamDecl {
    ParamDecl::new(DefaultValue::Str(default))
}
/// A boolean parameter with this default.
pub const fn boolean(default: bool) -> ParamDecl {
    ParamDecl::new(DefaultValue::Bool(default))
}

impl ParamDecl {
    const fn new(default: DefaultValue) -> ParamDecl {
        ParamDecl {
            name: "",
            default,
            unit: "",
            min: None,
            max: None,
            choices: &[],
            origin: Origin::Paper,
            description: "",
        }
    }
    pub const fn named(mut self, name: &'static str) -> Self {
        self.name = name;
        self
    }
    pub const fn unit(mut self, unit: &'static str) -> Self {
        self.unit = unit;
        self
    }
    pub const fn min(mut self, min: f64) -> Self {
        self.min = Some(min);
        self
    }
    pub const fn max(mut self, max: f64) -> Self {
        self.max = Some(max);
        self
    }
    pub const fn range(self, min: f64, max: f64) -> Self {
        self.min(min).max(max)
    }
    pub const fn one_of(mut self, choices: &'static [&'static str]) -> Self {
        self.choices = choices;
        self
    }
    /// The paper's value; `description` says what it is.
    pub const fn paper(mut self, description: &'static str) -> Self {
        self.origin = Origin::Paper;
        self.description = description;
        self
    }
    /// A CHOICE of ours (spec); `description` says what and why.
    pub const fn choice(mut self, description: &'static str) -> Self {
        self.origin = Origin::Choice;
        self.description = description;
        self
    }
    pub fn ty(&self) -> ParamType {
        self.default.ty()
    }

    /// Check a value read from an experiment file: the value in the declared
    /// type (an integer given for a float parameter becomes a float), or every
    /// reason it is refused.
    pub fn check(&self, v: &Value) -> Result<Value, String> {
        let v = match (self.ty(), v) {
            (ParamType::Float, Value::Int(i)) => Value::Float(*i as f64),
            (ParamType::Float, Value::Float(_))
            | (ParamType::Int, Value::Int(_))
            | (ParamType::Str, Value::Str(_))
            | (ParamType::Bool, Value::Bool(_)) => v.clone(),
            (t, v) => {
                return Err(format!(
                    "`{}` is {} parameter, got {} ({})",
                    self.name,
                    match t {
                        ParamType::Int => "an integer",
                        ParamType::Float => "a float",
                        ParamType::Str => "a string",
                        ParamType::Bool => "a boolean",
                    },
                    v.kind(),
                    v.canonical()
                ));
            }
        };
        if let Some(x) = v.as_f64() {
            if !x.is_finite() {
                return Err(format!("`{}` = {} is not finite", self.name, v.canonical()));
            }
            if self.min.is_some_and(|lo| x < lo) || self.max.is_some_and(|hi| x > hi) {
                return Err(format!(
                    "`{}` = {} is out of range [{}, {}]",
                    self.name,
                    v.canonical(),
                    self.min.map_or("-inf".into(), |x| x.to_string()),
                    self.max.map_or("inf".into(), |x| x.to_string())
                ));
            }
        }
        if let Value::Str(s) = &v {
            if !self.choices.is_empty() && !self.choices.contains(&s.as_str()) {
                return Err(format!(
                    "`{}` = `{s}` is not one of {}",
                    self.name,
                    self.choices.join(", ")
                ));
            }
        }
        Ok(v)
    }
}

/// A parameter a stage asked for is missing or has another type: a
/// declaration and its struct field disagree (a bug, not an input error —
/// inputs are checked at load time).
#[derive(Debug, thiserror::Error)]
#[error("parameter `{name}`: {message}")]
pub struct ParamError {
    pub name: String,
    pub message: String,
}

/// Reading one typed field of a [`parameters!`](crate::parameters) struct.
pub trait FromParam: Sized {
    fn from_param(p: &Params, name: &str) -> Result<Self, ParamError>;
}

fn get<'a>(p: &'a Params, name: &str) -> Result<&'a Value, ParamError> {
    p.get(name).ok_or_else(|| ParamError {
        name: name.to_string(),
        message: "missing".into(),
    })
}

fn wrong(name: &str, want: &str, v: &Value) -> ParamError {
    ParamError {
        name: name.to_string(),
        message: format!("expected {want}, found {}", v.canonical()),
    }
}

impl FromParam for f64 {
    fn from_param(p: &Params, name: &str) -> Result<Self, ParamError> {
        match get(p, name)? {
            Value::Float(f) => Ok(*f),
            v => Err(wrong(name, "a float", v)),
        }
    }
}
impl FromParam for i64 {
    fn from_param(p: &Params, name: &str) -> Result<Self, ParamError> {
        match get(p, name)? {
            Value::Int(i) => Ok(*i),
            v => Err(wrong(name, "an integer", v)),
        }
    }
}
impl FromParam for u64 {
    fn from_param(p: &Params, name: &str) -> Result<Self, ParamError> {
        match get(p, name)? {
            Value::Int(i) if *i >= 0 => Ok(*i as u64),
            v => Err(wrong(name, "a non-negative integer", v)),
        }
    }
}
impl FromParam for usize {
    fn from_param(p: &Params, name: &str) -> Result<Self, ParamError> {
        u64::from_param(p, name).map(|u| u as usize)
    }
}
impl FromParam for bool {
    fn from_param(p: &Params, name: &str) -> Result<Self, ParamError> {
        match get(p, name)? {
            Value::Bool(b) => Ok(*b),
            v => Err(wrong(name, "a boolean", v)),
        }
    }
}
impl FromParam for String {
    fn from_param(p: &Params, name: &str) -> Result<Self, ParamError> {
        match get(p, name)? {
            Value::Str(s) => Ok(s.clone()),
            v => Err(wrong(name, "a string", v)),
        }
    }
}

/// Declares a study's parameters once: a typed struct (one field per
/// parameter, named as in the YAML files), its declarations `DECLS` (for the
/// loader, `repro schema` and the report) and `read` (params → struct).
///
/// ```
/// use contract::param::{float, int};
/// contract::parameters! {
///     /// Parameters of a tiny study.
///     pub struct Tiny {
///         /// Number of things.
///         count: u64 = int(10).min(1.0).choice("how many"),
///         speed: f64 = float(1.5).unit("m/s").paper("the paper's speed"),
///     }
/// }
/// let p = contract::Params::from([
///     ("count".to_string(), contract::Value::Int(3)),
///     ("speed".to_string(), contract::Value::Float(2.0)),
/// ]);
/// let t = Tiny::read(&p).unwrap();
/// assert_eq!((t.count, t.speed), (3, 2.0));
/// assert_eq!(Tiny::DECLS[1].unit, "m/s");
/// ```
#[macro_export]
macro_rules! parameters {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $( $(#[$fmeta:meta])* $field:ident : $ty:ty = $decl:expr ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[allow(non_snake_case)]
        #[derive(Clone, Debug, PartialEq)]
        $vis struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }
        impl $name {
            /// The declarations, in declaration order.
            pub const DECLS: &'static [$crate::ParamDecl] =
                &[ $( $decl.named(stringify!($field)) ),* ];
            /// The typed parameters of a task (checked at load time).
            pub fn read(p: &$crate::Params) -> ::std::result::Result<Self, $crate::ParamError> {
                Ok($name {
                    $( $field: <$ty as $crate::FromParam>::from_param(p, stringify!($field))?, )*
                })
            }
            /// Every parameter at its default.
            pub fn defaults() -> $crate::Params {
                Self::DECLS.iter().map(|d| (d.name.to_string(), d.default.value())).collect()
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::parameters! {
        struct P {
            n: u64 = int(4).min(1.0).choice("count"),
            x: f64 = float(0.5).range(0.0, 1.0).paper("fraction"),
            mode: String = string("a").one_of(&["a", "b"]).choice("mode"),
        }
    }

    #[test]
    fn check_types_ranges_and_choices() {
        let n = &P::DECLS[0];
        assert_eq!(n.check(&Value::Int(3)), Ok(Value::Int(3)));
        let e = n.check(&Value::Float(500.5)).unwrap_err();
        assert!(e.contains("integer") && e.contains("500.5"), "{e}");
        assert!(
            n.check(&Value::Int(0))
                .unwrap_err()
                .contains("out of range")
        );
        let x = &P::DECLS[1];
        assert_eq!(x.check(&Value::Int(1)), Ok(Value::Float(1.0)));
        assert!(x.check(&Value::Float(1.5)).is_err());
        assert!(x.check(&Value::Str("y".into())).is_err());
        assert!(x.check(&Value::Float(f64::NAN)).is_err());
        let m = &P::DECLS[2];
        assert!(
            m.check(&Value::Str("c".into()))
                .unwrap_err()
                .contains("a, b")
        );
        assert_eq!(m.origin, Origin::Choice);
        assert_eq!(x.origin, Origin::Paper);
    }

    #[test]
    fn read_defaults_and_mismatch() {
        let p = P::read(&P::defaults()).unwrap();
        assert_eq!(
            p,
            P {
                n: 4,
                x: 0.5,
                mode: "a".into()
            }
        );
        let mut bad = P::defaults();
        bad.insert("x".into(), Value::Str("no".into()));
        assert_eq!(P::read(&bad).unwrap_err().name, "x");
    }

    #[test]
    fn labels_and_canonical_text() {
        assert_eq!(Value::Float(1.0).label(), "1.00");
        assert_eq!(Value::Float(0.125).label(), "0.125");
        assert_eq!(Value::Float(1e-5).canonical(), "1e-5");
        assert_eq!(Value::Int(3).label(), "3");
    }
}
