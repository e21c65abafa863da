//! Reading, writing and editing scenarios as TOML (`RUN/scenario.toml`).
//!
//! A scenario file names its `preset` (default `conventional`) and overrides any of
//! its parameters; keys it does not give keep the preset's value. Every key must
//! exist and every value must have the type of the parameter it replaces (an integer
//! is accepted for a real number); errors name the file and the dotted key. Ranges
//! are checked separately by [`Scenario::validate`].

use std::path::Path;

use toml::{Table, Value};

use super::{Scenario, SimError};

impl Scenario {
    /// Reads a scenario file (see the module doc); errors name the file.
    pub fn from_toml_file(path: &Path) -> Result<Scenario, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Scenario::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses scenario text; `origin_name` (a file name) prefixes every error.
    ///
    /// ```
    /// use rowslam::sim::Scenario;
    /// let s = Scenario::from_toml_str("preset = \"windy\"\n[run]\nlength_m = 12\n", "my.toml").unwrap();
    /// assert_eq!((s.preset.as_str(), s.run.length_m), ("windy", 12.0));
    /// let err = Scenario::from_toml_str("[run]\nlenght_m = 12\n", "my.toml").unwrap_err();
    /// assert!(err.to_string().contains("my.toml") && err.to_string().contains("run.lenght_m"));
    /// ```
    pub fn from_toml_str(text: &str, origin_name: &str) -> Result<Scenario, SimError> {
        let user: Table = text.parse().map_err(|e: toml::de::Error| SimError::Parse {
            origin: origin_name.to_string(),
            message: e.to_string(),
        })?;
        let preset = match user.get("preset") {
            None => "conventional".to_string(),
            Some(Value::String(name)) => name.clone(),
            Some(other) => {
                return Err(SimError::BadValue {
                    origin: origin_name.to_string(),
                    key: "preset".to_string(),
                    message: format!("expected a preset name, found {}", type_name(other)),
                })
            }
        };
        let base = Scenario::preset(&preset).map_err(|e| SimError::BadValue {
            origin: origin_name.to_string(),
            key: "preset".to_string(),
            message: e.to_string(),
        })?;
        let mut table = base.to_table(origin_name)?;
        overlay(&mut table, &user, "", origin_name)?;
        from_table(table, origin_name)
    }

    /// Every parameter, resolved, as a TOML document that
    /// [`Scenario::from_toml_str`] reads back equal.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self)
            .unwrap_or_else(|e| format!("# the scenario could not be written: {e}\n"));
        format!(
            "# rowslam scenario: every parameter, resolved from preset `{}`.\n\
             # Units are in the key names; see rowslam::sim::Scenario for sources.\n\n{body}",
            self.preset
        )
    }

    /// Applies one `dotted.key=value` assignment, the value parsed as TOML (an
    /// unquoted word is taken as a string where the parameter is one). Unknown keys
    /// and values of the wrong type are errors naming the key. The preset cannot be
    /// changed this way: it is the base the other parameters start from.
    ///
    /// ```
    /// use rowslam::sim::Scenario;
    /// let mut s = Scenario::preset("conventional").unwrap();
    /// s.set("detector.miss_rate=0.2").unwrap();
    /// assert_eq!(s.detector.miss_rate, 0.2);
    /// assert!(s.set("detector.mis_rate=0.2").unwrap_err().to_string().contains("detector.mis_rate"));
    /// ```
    pub fn set(&mut self, assignment: &str) -> Result<(), SimError> {
        let fail = |message: String| SimError::Assignment {
            assignment: assignment.to_string(),
            message,
        };
        let (key, text) = assignment
            .split_once('=')
            .ok_or_else(|| fail("expected `dotted.key=value`".to_string()))?;
        let (key, text) = (key.trim(), text.trim());
        if key.is_empty() {
            return Err(fail("the key is empty".to_string()));
        }
        if key == "preset" {
            return Err(fail(
                "the preset is the base of a scenario: choose it when the scenario is made"
                    .to_string(),
            ));
        }
        let origin = format!("set `{assignment}`");
        let mut table = self.to_table(&origin)?;
        let mut slot: &mut Table = &mut table;
        let parts: Vec<&str> = key.split('.').map(str::trim).collect();
        let (last, sections) = parts
            .split_last()
            .ok_or_else(|| fail("the key is empty".to_string()))?;
        for (depth, part) in sections.iter().enumerate() {
            let path = parts[..=depth].join(".");
            slot = match slot.get_mut(*part) {
                Some(Value::Table(t)) => t,
                Some(_) => {
                    return Err(SimError::BadValue {
                        origin,
                        key: path,
                        message: "is a value, not a section".to_string(),
                    })
                }
                None => return Err(SimError::UnknownKey { origin, key: path }),
            };
        }
        let current = slot.get_mut(*last).ok_or_else(|| SimError::UnknownKey {
            origin: origin.clone(),
            key: key.to_string(),
        })?;
        let value = match text.parse::<Value>() {
            Ok(v) => v,
            Err(_) if matches!(current, Value::String(_)) => Value::String(text.to_string()),
            Err(_) => {
                return Err(SimError::BadValue {
                    origin,
                    key: key.to_string(),
                    message: format!("`{text}` is not a TOML value"),
                })
            }
        };
        match (&mut *current, &value) {
            (Value::Table(section), Value::Table(user)) => overlay(section, user, key, &origin)?,
            _ => *current = coerce(current, &value, key, &origin)?,
        }
        *self = from_table(table, &origin)?;
        Ok(())
    }

    fn to_table(&self, origin: &str) -> Result<Table, SimError> {
        Table::try_from(self).map_err(|e| SimError::Parse {
            origin: origin.to_string(),
            message: format!("the scenario could not be written as TOML: {e}"),
        })
    }
}

fn from_table(table: Table, origin: &str) -> Result<Scenario, SimError> {
    table
        .try_into()
        .map_err(|e: toml::de::Error| SimError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })
}

/// Writes `user` over `base`, key by key; `prefix` is the dotted path of `base`.
fn overlay(base: &mut Table, user: &Table, prefix: &str, origin: &str) -> Result<(), SimError> {
    for (name, value) in user {
        let key = if prefix.is_empty() {
            name.clone()
        } else {
            format!("{prefix}.{name}")
        };
        let slot = base.get_mut(name).ok_or_else(|| SimError::UnknownKey {
            origin: origin.to_string(),
            key: key.clone(),
        })?;
        match (&mut *slot, value) {
            (Value::Table(section), Value::Table(inner)) => overlay(section, inner, &key, origin)?,
            _ => *slot = coerce(slot, value, &key, origin)?,
        }
    }
    Ok(())
}

/// `value` in the type of `template`, or an error naming `key`.
fn coerce(template: &Value, value: &Value, key: &str, origin: &str) -> Result<Value, SimError> {
    let bad = |message: String| SimError::BadValue {
        origin: origin.to_string(),
        key: key.to_string(),
        message,
    };
    match (template, value) {
        (Value::Float(_), Value::Float(_)) => Ok(value.clone()),
        (Value::Float(_), Value::Integer(i)) => Ok(Value::Float(*i as f64)),
        (Value::Integer(_), Value::Integer(i)) if *i < 0 => {
            Err(bad(format!("expected a non-negative integer, found {i}")))
        }
        (Value::Integer(_), Value::Integer(_))
        | (Value::Boolean(_), Value::Boolean(_))
        | (Value::String(_), Value::String(_)) => Ok(value.clone()),
        (Value::Array(items), Value::Array(new)) => {
            let coerced = match items.first() {
                Some(element) => new
                    .iter()
                    .enumerate()
                    .map(|(i, v)| coerce(element, v, &format!("{key}[{i}]"), origin))
                    .collect::<Result<Vec<_>, _>>()?,
                None => new.clone(),
            };
            if is_fixed_length(key) && coerced.len() != items.len() {
                return Err(bad(format!(
                    "expected {} numbers, found {}",
                    items.len(),
                    coerced.len()
                )));
            }
            Ok(Value::Array(coerced))
        }
        (Value::Table(_), _) => Err(bad(format!("is a section, found {}", type_name(value)))),
        _ => Err(bad(format!(
            "expected {}, found {}",
            type_name(template),
            type_name(value)
        ))),
    }
}

/// Arrays of a fixed length: positions, offsets and tangent sigmas.
fn is_fixed_length(key: &str) -> bool {
    !key.ends_with("frame_gaps")
}

fn type_name(value: &Value) -> &'static str {
    match value {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a number",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}
