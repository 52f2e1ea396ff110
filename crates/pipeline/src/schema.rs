//! The JSON Schema of experiment files (`repro schema`), derived from the
//! studies' parameter declarations: one branch per study, with each
//! parameter's type, range, allowed values, unit, default and origin.

use crate::stage::Study;
use contract::{Origin, ParamDecl, ParamType};
use serde_json::{Value, json};

fn param_schema(d: &ParamDecl) -> Value {
    let mut v = json!({
        "type": match d.ty() {
            ParamType::Int => "integer",
            ParamType::Float => "number",
            ParamType::Str => "string",
            ParamType::Bool => "boolean",
        },
        "description": format!(
            "{}{}{}",
            d.description,
            if d.unit.is_empty() { String::new() } else { format!(" [{}]", d.unit) },
            match d.origin {
                Origin::Paper => " (paper value)",
                Origin::Choice => " (CHOICE: ours, not the paper's)",
            }
        ),
        "default": match d.default.value() {
            contract::Value::Int(i) => json!(i),
            contract::Value::Float(f) => json!(f),
            contract::Value::Str(s) => json!(s),
            contract::Value::Bool(b) => json!(b),
        },
    });
    if let Some(lo) = d.min {
        v["minimum"] = json!(lo);
    }
    if let Some(hi) = d.max {
        v["maximum"] = json!(hi);
    }
    if !d.choices.is_empty() {
        v["enum"] = json!(d.choices);
    }
    v
}

/// The schema of one study's experiment files.
fn study_schema(s: &dyn Study) -> Value {
    let decl = s.decl();
    let props: serde_json::Map<String, Value> = decl
        .params
        .iter()
        .map(|d| (d.name.to_string(), param_schema(d)))
        .collect();
    let lists: serde_json::Map<String, Value> = decl
        .params
        .iter()
        .map(|d| {
            (
                d.name.to_string(),
                json!({"type": "array", "items": param_schema(d), "minItems": 1}),
            )
        })
        .collect();
    let list = json!({"type": "object", "additionalProperties": false, "properties": lists});
    let grid = json!({
        "type": "object", "additionalProperties": false,
        "properties": {"cartesian": list, "zip": list, "replicates": {"oneOf": [{"type": "integer", "minimum": 1}, {"type": "array", "items": {"type": "integer", "minimum": 1}}]}, "seed": {"type": "integer", "minimum": 0}}
    });
    let mut profile = props.clone();
    profile.insert("grid".into(), grid.clone());
    let stages: Vec<&str> = s.stages().into_iter().map(|(n, _)| n).collect();
    json!({
        "title": decl.title,
        "type": "object",
        "additionalProperties": false,
        "required": ["name", "study"],
        "properties": {
            "name": {"type": "string"},
            "study": {"const": decl.name},
            "description": {"type": "string"},
            "parameters": {"type": "object", "additionalProperties": false, "properties": props},
            "grid": grid,
            "profiles": {"type": "object", "additionalProperties": {"type": "object", "additionalProperties": false, "properties": profile}},
            "stages": {"type": "array", "items": {"enum": stages}}
        }
    })
}

/// The JSON Schema of an experiment file for the given studies.
pub fn experiment_schema(studies: &[Box<dyn Study>]) -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "repro experiment",
        "oneOf": studies
            .iter()
            .filter(|s| !s.stages().is_empty())
            .map(|s| study_schema(s.as_ref()))
            .collect::<Vec<_>>(),
    })
}
