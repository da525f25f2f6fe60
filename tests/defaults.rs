//! configs/default.toml against the built-in defaults (`Config::default()`).
//!
//! The README, docs/config.md and users read configs/default.toml as *the* defaults: its
//! header says every key is listed with its value. A key that the code knows and the file
//! omits is a default nobody can see there; a key the file has and the code lacks is
//! refused on load; a value that differs means a scene run with a key left out is not the
//! scene the file describes. So the two are walked key by key, in both directions, and every
//! difference is reported with its full key path. Values must be spelled exactly: floats are
//! compared bit for bit, and an integer where the default is a float (which the loader
//! would accept and convert) counts as a difference. No MPI is needed.

use granpack::config::{self, Config};
use toml::Value;

const FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml");

/// A value as a message shows it: its TOML kind and its value.
fn shown(v: &Value) -> String {
    let kind = match v {
        Value::String(_) => "string",
        Value::Integer(_) => "integer",
        Value::Float(_) => "float",
        Value::Boolean(_) => "boolean",
        Value::Datetime(_) => "date",
        Value::Array(_) => "array",
        Value::Table(_) => "table",
    };
    match v {
        Value::Table(_) => kind.to_string(),
        Value::Float(x) => format!("{kind} {x:e}"),
        other => format!("{kind} {other}"),
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Walk `file` and `code` together; every difference is pushed onto `diffs`.
fn compare(path: &str, file: &Value, code: &Value, diffs: &mut Vec<String>) {
    match (file, code) {
        (Value::Table(f), Value::Table(c)) => {
            for (k, fv) in f {
                // `base = "other.toml"` chains files; it is not a setting of the scene.
                if path.is_empty() && k == "base" {
                    continue;
                }
                match c.get(k) {
                    Some(cv) => compare(&join(path, k), fv, cv, diffs),
                    None => diffs.push(format!(
                        "{}: in default.toml ({}) but not a built-in default",
                        join(path, k),
                        shown(fv)
                    )),
                }
            }
            for (k, cv) in c {
                if !f.contains_key(k) {
                    diffs.push(format!(
                        "{}: built-in default ({}) missing from default.toml",
                        join(path, k),
                        shown(cv)
                    ));
                }
            }
        }
        (Value::Array(f), Value::Array(c)) => {
            if f.len() != c.len() {
                diffs.push(format!(
                    "{path}: default.toml has {} items, the built-in default {}",
                    f.len(),
                    c.len()
                ));
                return;
            }
            for (i, (fv, cv)) in f.iter().zip(c).enumerate() {
                compare(&format!("{path}[{i}]"), fv, cv, diffs);
            }
        }
        (Value::Float(f), Value::Float(c)) if f.to_bits() == c.to_bits() => {}
        (f, c) if std::mem::discriminant(f) == std::mem::discriminant(c) && f == c => {}
        (f, c) => diffs.push(format!(
            "{path}: default.toml has {}, the built-in default is {}",
            shown(f),
            shown(c)
        )),
    }
}

#[test]
fn default_toml_spells_the_built_in_defaults_key_by_key() {
    let text = std::fs::read_to_string(FILE).expect("configs/default.toml is readable");
    let file: Value = toml::from_str(&text).expect("configs/default.toml is valid TOML");
    let code = Value::try_from(Config::default()).expect("the default config serialises");
    let mut diffs = Vec::new();
    compare("", &file, &code, &mut diffs);
    assert!(
        diffs.is_empty(),
        "configs/default.toml and Config::default() differ:\n  {}",
        diffs.join("\n  ")
    );
}

#[test]
fn default_toml_loads_to_the_built_in_defaults() {
    // The same through the loader (key checks, serde names such as `[box]`).
    let loaded = config::load(FILE, &[]).expect("configs/default.toml loads");
    assert_eq!(loaded.config, Config::default());
}

#[test]
fn the_comparison_reports_each_difference_with_its_key_path() {
    // The walk itself: a missing key either way, a changed float, an integer for a float.
    let code: Value = toml::from_str(
        "[run]\ndt = 2e-7\ngravity = [0.0, 0.0, -9.81]\n[particles]\ndensity = 2504.0\n",
    )
    .unwrap();
    let file: Value = toml::from_str(
        "base = \"x.toml\"\n[run]\ndt = 2.0000000000000002e-7\ngravity = [0.0, 0.0, -9.8]\n\
         extra = 1\n[particles]\ndensity = 2504\n",
    )
    .unwrap();
    let mut diffs = Vec::new();
    compare("", &file, &code, &mut diffs);
    let text = diffs.join("\n");
    for key in [
        "run.dt:",
        "run.gravity[2]:",
        "run.extra: in default.toml",
        "particles.density: default.toml has integer 2504",
    ] {
        assert!(text.contains(key), "no `{key}` in:\n{text}");
    }
    assert_eq!(diffs.len(), 4, "{text}");
    let mut back = Vec::new();
    compare("", &code, &file, &mut back);
    assert!(
        back.iter()
            .any(|d| d.starts_with("run.extra: built-in default")),
        "{back:?}"
    );
}

/// Every key's full path, depth first.
fn key_paths(v: &Value, prefix: &str, out: &mut Vec<String>) {
    if let Value::Table(t) = v {
        for (k, sub) in t {
            let path = join(prefix, k);
            if sub.is_table() {
                key_paths(sub, &path, out);
            } else {
                out.push(path);
            }
        }
    }
}

#[test]
fn docs_config_md_has_a_row_for_every_key() {
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/config.md")).unwrap();
    let mut keys = Vec::new();
    key_paths(&Value::try_from(Config::default()).unwrap(), "", &mut keys);
    let missing: Vec<&String> = keys
        .iter()
        .filter(|k| !doc.contains(&format!("`{k}`")))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/config.md names no `key` for: {missing:?}"
    );
}
