//! Walking a JSON value with its path, so every error names where it is.

use serde_json::{Map, Value};

/// An error in a JSON file, at a JSON path such as `inputs.v0[3]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JsonError {
    pub file: String,
    /// Empty for the whole document.
    pub path: String,
    pub message: String,
}

impl std::fmt::Display for JsonError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.path.is_empty() {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}: {}: {}", self.file, self.path, self.message)
        }
    }
}

impl std::error::Error for JsonError {}

/// A position in a document: the file and the path to the current value.
#[derive(Clone)]
pub struct At<'a> {
    pub file: &'a str,
    pub path: String,
}

pub fn kind_of(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("{b}"),
        Value::Number(n) => format!("the number {n}"),
        Value::String(s) if s.len() > 40 => {
            format!("a string \"{}...\"", &s[..s.floor_char_boundary_compat(37)])
        }
        Value::String(s) => format!("the string \"{s}\""),
        Value::Array(a) => format!("an array of {}", a.len()),
        Value::Object(_) => "an object".into(),
    }
}

trait FloorBoundary {
    fn floor_char_boundary_compat(&self, i: usize) -> usize;
}
impl FloorBoundary for str {
    fn floor_char_boundary_compat(&self, mut i: usize) -> usize {
        while i > 0 && !self.is_char_boundary(i) {
            i -= 1;
        }
        i
    }
}

impl<'a> At<'a> {
    pub fn root(file: &'a str) -> At<'a> {
        At { file, path: String::new() }
    }

    pub fn field(&self, name: &str) -> At<'a> {
        At {
            file: self.file,
            path: if self.path.is_empty() { name.to_string() } else { format!("{}.{name}", self.path) },
        }
    }

    pub fn index(&self, i: usize) -> At<'a> {
        At { file: self.file, path: format!("{}[{i}]", self.path) }
    }

    pub fn err(&self, message: impl Into<String>) -> JsonError {
        JsonError { file: self.file.to_string(), path: self.path.clone(), message: message.into() }
    }

    pub fn expected(&self, what: &str, found: &Value) -> JsonError {
        self.err(format!("expected {what}, found {}", kind_of(found)))
    }

    pub fn object<'v>(&self, v: &'v Value, allowed: &[&str]) -> Result<&'v Map<String, Value>, JsonError> {
        let Value::Object(map) = v else {
            return Err(self.expected("an object", v));
        };
        for key in map.keys() {
            if !allowed.contains(&key.as_str()) {
                return Err(self.field(key).err(format!("unknown field: expected one of {}", allowed.join(", "))));
            }
        }
        Ok(map)
    }

    pub fn array<'v>(&self, v: &'v Value) -> Result<&'v Vec<Value>, JsonError> {
        match v {
            Value::Array(a) => Ok(a),
            _ => Err(self.expected("an array", v)),
        }
    }

    /// A whole number in `range`.
    pub fn uint(&self, v: &Value, range: std::ops::RangeInclusive<u64>) -> Result<u64, JsonError> {
        let what = format!("a whole number in {}..={}", range.start(), range.end());
        match v.as_u64() {
            Some(n) if range.contains(&n) => Ok(n),
            _ => Err(self.expected(&what, v)),
        }
    }

    /// An f32: a JSON number within f32 range, or one of the strings "nan", "inf", "-inf".
    pub fn f32(&self, v: &Value) -> Result<f32, JsonError> {
        match v {
            Value::Number(n) => {
                let x = n.as_f64().unwrap_or(f64::NAN);
                if x.is_finite() && x.abs() > f32::MAX as f64 {
                    return Err(self.err(format!("{n} is outside the range of f32 (about ±3.4e38)")));
                }
                Ok(x as f32)
            }
            Value::String(s) => match s.as_str() {
                "nan" | "NaN" => Ok(f32::NAN),
                "inf" | "+inf" | "Infinity" => Ok(f32::INFINITY),
                "-inf" | "-Infinity" => Ok(f32::NEG_INFINITY),
                _ => Err(self.expected("a number (or \"nan\", \"inf\", \"-inf\")", v)),
            },
            _ => Err(self.expected("a number", v)),
        }
    }

    pub fn f32_array(&self, v: &Value, len: Option<usize>) -> Result<Vec<f32>, JsonError> {
        let a = self.array(v)?;
        if let Some(n) = len {
            if a.len() != n {
                return Err(self.err(format!("expected {n} numbers, found {}", a.len())));
            }
        }
        a.iter().enumerate().map(|(i, x)| self.index(i).f32(x)).collect()
    }

    pub fn string<'v>(&self, v: &'v Value, choices: &[&str]) -> Result<&'v str, JsonError> {
        match v {
            Value::String(s) if choices.is_empty() || choices.contains(&s.as_str()) => Ok(s),
            _ => Err(self.expected(
                &if choices.is_empty() {
                    "a string".to_string()
                } else {
                    format!("one of {}", choices.iter().map(|c| format!("\"{c}\"")).collect::<Vec<_>>().join(", "))
                },
                v,
            )),
        }
    }
}

/// Parses JSON text, turning a syntax error into a message with line and column.
pub fn parse(file: &str, text: &str) -> Result<Value, JsonError> {
    serde_json::from_str(text).map_err(|e| JsonError {
        file: format!("{file}:{}:{}", e.line(), e.column()),
        path: String::new(),
        message: format!("not valid JSON: {}", strip_position(&e.to_string())),
    })
}

fn strip_position(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg.to_string(),
    }
}
