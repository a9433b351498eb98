//! The configuration layers, last wins: the defaults, then `--config FILE`,
//! then each `--set key=value` in order. Every layer is checked against the
//! defaults' tree: unknown keys and values of the wrong type are errors
//! naming the dotted key.

use std::path::{Path, PathBuf};

use toml::Value;

use super::schema::Settings;
use crate::error::{Error, Result};

/// Configuration sources shared by the subcommands.
#[derive(Debug, clap::Args, Clone, Default, PartialEq)]
pub struct ConfigSource {
    /// TOML configuration file (see `dnmpc config --print`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one setting, dotted key, e.g. `--set quadrotor.m=0.7`; repeatable, applied after --config.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<String>,
}

impl ConfigSource {
    /// The validated settings of these sources.
    pub fn load(&self) -> Result<Settings> {
        Settings::load(self.config.as_deref(), &self.set)
    }
}

impl Settings {
    /// Builds settings from the defaults, an optional TOML file and
    /// `key=value` overrides (in that order), then validates them.
    pub fn load(config: Option<&Path>, sets: &[String]) -> Result<Settings> {
        let mut tree = Value::try_from(Settings::default()).expect("defaults serialise");
        if let Some(path) = config {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
            let file: toml::Table = text.parse().map_err(|e: toml::de::Error| {
                let line = e
                    .span()
                    .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
                    .unwrap_or(1);
                let reason = e.message().replace('\n', " ");
                Error::FileLine {
                    file: path.to_path_buf(),
                    line,
                    reason: format!("TOML syntax error: {}", reason.trim()),
                }
            })?;
            overlay(&mut tree, &Value::Table(file), "")?;
        }
        for arg in sets {
            let (key, raw) = arg
                .split_once('=')
                .ok_or_else(|| Error::BadSetArgument { arg: arg.clone() })?;
            let key = key.trim();
            if key.is_empty() {
                return Err(Error::BadSetArgument { arg: arg.clone() });
            }
            let value = parse_value(raw.trim());
            set_path(&mut tree, key, value)?;
        }
        let s = from_tree(&tree, "settings")?;
        s.validate()?;
        Ok(s)
    }

    /// Sets one dotted key (as `--set` does) and re-validates.
    pub fn with(&self, key: &str, value: &str) -> Result<Settings> {
        let mut tree = Value::try_from(self.clone()).expect("settings serialise");
        set_path(&mut tree, key, parse_value(value))?;
        let s = from_tree(&tree, key)?;
        s.validate()?;
        Ok(s)
    }
}

/// Every leaf key of a settings tree, dotted.
pub fn leaf_keys() -> Vec<String> {
    fn walk(v: &Value, prefix: &str, out: &mut Vec<String>) {
        if let Value::Table(t) = v {
            for (k, v) in t {
                let p = join(prefix, k);
                if v.is_table() {
                    out.push(p.clone());
                    walk(v, &p, out);
                } else {
                    out.push(p);
                }
            }
        }
    }
    let mut out = Vec::new();
    walk(
        &Value::try_from(Settings::default()).expect("defaults serialise"),
        "",
        &mut out,
    );
    out
}

fn parse_value(raw: &str) -> Value {
    // a TOML value if it parses as one (numbers, booleans, nan, arrays,
    // quoted strings), otherwise the raw text as a string
    match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| Value::String(raw.to_string())),
        Err(_) => Value::String(raw.to_string()),
    }
}

fn allowed_keys(t: &toml::Table) -> String {
    t.keys().cloned().collect::<Vec<_>>().join(", ")
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a number",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

/// Replaces `slot` (a default) by `new`, checking the type against the
/// default's; integers are accepted where a number is expected.
fn assign(slot: &mut Value, new: &Value, path: &str) -> Result<()> {
    let coerced = match (&*slot, new) {
        (Value::Float(_), Value::Integer(i)) => Value::Float(*i as f64),
        (Value::Float(_), Value::Float(_))
        | (Value::Integer(_), Value::Integer(_))
        | (Value::String(_), Value::String(_))
        | (Value::Boolean(_), Value::Boolean(_)) => new.clone(),
        (Value::Array(old), Value::Array(items)) => {
            if old.len() != items.len() {
                return Err(Error::invalid(
                    path,
                    format!(
                        "expected an array of {} numbers, got {}",
                        old.len(),
                        items.len()
                    ),
                ));
            }
            let mut out = Vec::with_capacity(items.len());
            for (i, (o, n)) in old.iter().zip(items).enumerate() {
                let mut o = o.clone();
                assign(&mut o, n, &format!("{path}[{i}]"))?;
                out.push(o);
            }
            Value::Array(out)
        }
        (Value::Table(_), _) => {
            return Err(Error::invalid(
                path,
                format!("is a section, not a value; set one of its keys, e.g. {path}.KEY=VALUE"),
            ))
        }
        (Value::Integer(_), Value::Float(f)) => {
            return Err(Error::invalid(
                path,
                format!("got {f}; allowed: an integer"),
            ))
        }
        (old, new) => {
            let want = match old {
                Value::Float(_) => "a number".to_string(),
                Value::String(s) => format!("a string (like \"{s}\")"),
                other => type_name(other).to_string(),
            };
            return Err(Error::invalid(
                path,
                format!("got {} ({new}); allowed: {want}", type_name(new)),
            ));
        }
    };
    *slot = coerced;
    Ok(())
}

fn overlay(tree: &mut Value, new: &Value, prefix: &str) -> Result<()> {
    let (Value::Table(dst), Value::Table(src)) = (tree, new) else {
        unreachable!("overlay is called on tables")
    };
    for (k, v) in src {
        let path = join(prefix, k);
        let allowed = allowed_keys(dst);
        let Some(slot) = dst.get_mut(k) else {
            return Err(Error::UnknownKey { key: path, allowed });
        };
        if slot.is_table() {
            if !v.is_table() {
                return Err(Error::invalid(
                    &path,
                    format!(
                        "is a section; write [{path}] with keys {}",
                        allowed_keys(slot.as_table().expect("table"))
                    ),
                ));
            }
            overlay(slot, v, &path)?;
        } else {
            assign(slot, v, &path)?;
        }
    }
    Ok(())
}

fn set_path(tree: &mut Value, key: &str, value: Value) -> Result<()> {
    let mut node = tree;
    let parts: Vec<&str> = key.split('.').collect();
    let mut prefix = String::new();
    for (i, part) in parts.iter().enumerate() {
        let Value::Table(t) = node else {
            return Err(Error::UnknownKey {
                key: key.to_string(),
                allowed: format!("'{prefix}' is a value, not a section"),
            });
        };
        let allowed = allowed_keys(t);
        let path = join(&prefix, part);
        let Some(next) = t.get_mut(*part) else {
            return Err(Error::UnknownKey { key: path, allowed });
        };
        if i + 1 == parts.len() {
            return assign(next, &value, &path);
        }
        node = next;
        prefix = path;
    }
    Ok(())
}

/// Deserialises the tree; an error (an unknown enum name, a negative count)
/// is attributed to the leaf that fails on its own.
fn from_tree(tree: &Value, hint: &str) -> Result<Settings> {
    match tree.clone().try_into::<Settings>() {
        Ok(s) => Ok(s),
        Err(e) => {
            let reason = e
                .message()
                .replace('\n', " ")
                .replace("expected u32", "allowed: an integer >= 0");
            // find the leaf that fails on its own (an unknown name, an out-of-range integer)
            let default = Value::try_from(Settings::default()).expect("defaults serialise");
            let key = find_bad_leaf(tree, &default, "").unwrap_or_else(|| hint.to_string());
            Err(Error::invalid(key, reason.trim().to_string()))
        }
    }
}

fn find_bad_leaf(tree: &Value, default: &Value, prefix: &str) -> Option<String> {
    let (Value::Table(t), Value::Table(d)) = (tree, default) else {
        return None;
    };
    for (k, v) in t {
        let p = join(prefix, k);
        match (v, d.get(k)) {
            (Value::Table(_), Some(dv)) => {
                if let Some(found) = find_bad_leaf(v, dv, &p) {
                    return Some(found);
                }
            }
            (v, Some(dv)) if v != dv => {
                // try this single change on the defaults
                let mut probe = default_root();
                if set_path(&mut probe, &p, v.clone()).is_ok()
                    && probe.try_into::<Settings>().is_err()
                {
                    return Some(p);
                }
            }
            _ => {}
        }
    }
    None
}

fn default_root() -> Value {
    Value::try_from(Settings::default()).expect("defaults serialise")
}

/// `prefix.k`, or `k` at the root.
pub(super) fn join(prefix: &str, k: &str) -> String {
    if prefix.is_empty() {
        k.to_string()
    } else {
        format!("{prefix}.{k}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::GyroscopicSign;

    #[test]
    fn set_dotted_keys() {
        let s = Settings::load(None, &["quadrotor.m=0.7".into(), "mpc.horizon=20".into()]).unwrap();
        assert_eq!(s.quadrotor.m, 0.7);
        assert_eq!(s.mpc.horizon, 20);
        let s = Settings::default()
            .with("plant.gyroscopic_sign", "printed")
            .unwrap();
        assert_eq!(s.plant.gyroscopic_sign, GyroscopicSign::Printed);
        let s = Settings::default()
            .with("scenario.step.target", "[1, 2, 3]")
            .unwrap();
        assert_eq!(s.scenario.step.target, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn bad_values_name_the_field() {
        let e = Settings::default()
            .with("quadrotor.m", "-1")
            .unwrap_err()
            .to_string();
        assert!(e.contains("quadrotor.m") && e.contains("> 0"), "{e}");
        let e = Settings::default()
            .with("quadrotor.mass", "1")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("quadrotor.mass") && e.contains("unknown key"),
            "{e}"
        );
        let e = Settings::default()
            .with("quadrotor.m", "nan")
            .unwrap_err()
            .to_string();
        assert!(e.contains("quadrotor.m") && e.contains("NaN"), "{e}");
        let e = Settings::default()
            .with("mpc.horizon", "0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("mpc.horizon"), "{e}");
        let e = Settings::default()
            .with("plant.gyroscopic_sign", "odd")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plant.gyroscopic_sign") && e.contains("printed"),
            "{e}"
        );
        let e = Settings::default()
            .with("quadrotor.m", "heavy")
            .unwrap_err()
            .to_string();
        assert!(e.contains("quadrotor.m") && e.contains("a number"), "{e}");
    }
}
