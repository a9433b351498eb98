//! `dnmpc config --print`: the settings as TOML, each key under its doc
//! comment from [`super::schema`].

use toml::Value;

use super::overlay::join;
use super::schema::{Documented, Settings};

impl Settings {
    /// The complete configuration as commented TOML (`dnmpc config --print`).
    pub fn to_commented_toml(&self) -> String {
        let tree = Value::try_from(self.clone()).expect("settings serialise");
        let mut out = String::from(
            "# dnmpc configuration: every value of SPEC.md with its default.\n\
             # Units SI, earth frame z up; state order x y z U V W phi theta psi P Q R.\n\
             # Use with `dnmpc run --config FILE`, or override one key with --set key=value.\n",
        );
        if let Value::Table(t) = &tree {
            emit_table(&mut out, t, "");
        }
        out
    }
}

/// The doc comment of the field at the dotted `key`.
fn doc_for(key: &str) -> Option<&'static str> {
    let path: Vec<&str> = key.split('.').collect();
    Settings::field_doc(&path)
}

fn emit_table(out: &mut String, t: &toml::Table, prefix: &str) {
    // leaves first, then sub-tables (TOML requires it)
    for (k, v) in t {
        if v.is_table() {
            continue;
        }
        let path = join(prefix, k);
        if let Some(d) = doc_for(&path) {
            out.push_str(&format!("# {d}\n"));
        }
        out.push_str(&format!("{k} = {v}\n"));
    }
    for (k, v) in t {
        if let Value::Table(sub) = v {
            let path = join(prefix, k);
            out.push('\n');
            if let Some(d) = doc_for(&path) {
                out.push_str(&format!("# {d}\n"));
            }
            out.push_str(&format!("[{path}]\n"));
            emit_table(out, sub, &path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::leaf_keys;

    #[test]
    fn every_field_has_a_comment_and_print_round_trips() {
        for k in leaf_keys() {
            assert!(doc_for(&k).is_some(), "no doc comment for {k}");
        }
        let text = Settings::default().to_commented_toml();
        let back: Settings = toml::from_str(&text).unwrap();
        assert_eq!(back, Settings::default());
    }
}
