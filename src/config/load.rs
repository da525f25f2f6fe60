//! Loading a scene file: TOML, `base` files merged under it, `--set` overrides, and the
//! check of every key and type against the schema (the default config as a TOML tree), so
//! that an error names the full key path and the keys allowed there.

use super::Config;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use toml::Value;

/// A config as read: the parsed values plus the text that produced them (written into
/// every output file so that a result can always be traced to its input).
#[derive(Debug, Clone)]
pub struct Loaded {
    pub config: Config,
    /// The effective config (file plus overrides) as TOML text.
    pub text: String,
    /// Where it came from, for messages.
    pub source: String,
}

/// The schema: every key the default config has, as a TOML tree.
fn schema() -> Value {
    Value::try_from(Config::default()).expect("the default config serialises")
}

/// Read `path`, apply `overrides` (`key.path=value`), check keys and types. A file may
/// start from another with a top-level `base = "other.toml"` (relative to the file): the
/// base is read first (recursively) and the file's tables are merged onto it, key by key.
pub fn load(path: &str, overrides: &[String]) -> Result<Loaded> {
    let value = read_tree(Path::new(path), &mut Vec::new())?;
    from_value(value, path, overrides)
}

/// Parse config text (see [`load`]); `source` names it in messages. The text must be
/// complete: `base` is a file-level key and is not resolved here.
pub fn from_text(text: &str, source: &str, overrides: &[String]) -> Result<Loaded> {
    from_value(parse(text, source)?, source, overrides)
}

/// Longest chain of `base` files.
const MAX_BASE_DEPTH: usize = 16;

fn parse(text: &str, source: &str) -> Result<Value> {
    toml::from_str(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].lines().count().max(1));
        let msg = e.message().replace('\n', " ");
        match line {
            Some(l) => Error::input(format!("{source}:{l}: malformed TOML: {msg}")),
            None => Error::input(format!("{source}: malformed TOML: {msg}")),
        }
    })
}

/// One file and its chain of bases, merged; each file's keys are checked in its own name.
fn read_tree(path: &Path, chain: &mut Vec<PathBuf>) -> Result<Value> {
    let source = path.display().to_string();
    let text =
        crate::files::input::read_text(path, "config file", crate::files::input::MAX_CONFIG_BYTES)?;
    let mut value = parse(&text, &source)?;
    let base = value.as_table_mut().and_then(|t| t.remove("base"));
    check_keys(&mut value, &schema(), "", &source)?;
    table_file_beside(&mut value, path, &source)?;
    let Some(base) = base else {
        return Ok(value);
    };
    let Value::String(name) = base else {
        return Err(Error::input(format!(
            "{source}: base: expected the name of a config file (a string), got {}",
            kind(&base)
        )));
    };
    let base_path = path.parent().unwrap_or(Path::new(".")).join(&name);
    let id = base_path.canonicalize().unwrap_or(base_path.clone());
    chain.push(path.canonicalize().unwrap_or(path.to_path_buf()));
    if chain.contains(&id) {
        return Err(Error::input(format!(
            "{source}: base: `{name}` is already part of this chain of bases (a file cannot build on itself)"
        )));
    }
    if chain.len() > MAX_BASE_DEPTH {
        return Err(Error::input(format!(
            "{source}: base: more than {MAX_BASE_DEPTH} levels of base files"
        )));
    }
    let mut merged = read_tree(&base_path, chain).map_err(|e| match e {
        Error::Input(m) => Error::input(format!("{m} (base of {source})")),
        other => other,
    })?;
    one_table_source(&mut merged, &value);
    merge(&mut merged, value);
    Ok(merged)
}

/// The `[particles]` table of a config tree, if it has one.
fn particles(value: &mut Value) -> Option<&mut toml::Table> {
    value.get_mut("particles").and_then(Value::as_table_mut)
}

/// A `particles.table_file` or `particles.file` is named relative to the file that names
/// it: rewritten as the path from here. One file gives the table's rows or their file,
/// not both.
fn table_file_beside(value: &mut Value, path: &Path, source: &str) -> Result<()> {
    let Some(p) = particles(value) else {
        return Ok(());
    };
    for key in ["table_file", "file"] {
        let Some(Value::String(name)) = p.get(key) else {
            continue;
        };
        if name.is_empty() {
            continue;
        }
        if key == "table_file" && p.get("table").is_some_and(is_given) {
            return Err(Error::input(format!(
                "{source}: particles.table_file: give the table's rows in particles.table or a CSV file in particles.table_file, not both"
            )));
        }
        let beside = path.parent().unwrap_or(Path::new(".")).join(name);
        p.insert(key.into(), Value::String(beside.display().to_string()));
    }
    Ok(())
}

/// A file (or `--set`) that gives the table's rows or its file replaces both of what
/// the config under it gave: the table comes from one source.
fn one_table_source(under: &mut Value, over: &Value) {
    let Some(o) = over.get("particles").and_then(Value::as_table) else {
        return;
    };
    if let Some(p) = particles(under) {
        for (given, replaced) in [("table", "table_file"), ("table_file", "table")] {
            if o.get(given).is_some_and(is_given) {
                p.remove(replaced);
            }
        }
    }
}

/// A table's rows or file given: not the empty default.
fn is_given(v: &Value) -> bool {
    match v {
        Value::Array(a) => !a.is_empty(),
        Value::String(s) => !s.is_empty(),
        _ => true,
    }
}

/// The rows of `particles.table_file` into `particles.table` (in metres and fractions),
/// unless the rows are there already (a stored config: the run read the file once).
fn inline_table(value: &mut Value, source: &str) -> Result<()> {
    let Some(p) = particles(value) else {
        return Ok(());
    };
    let file = match p.get("table_file") {
        Some(Value::String(f)) if !f.is_empty() => f.clone(),
        _ => return Ok(()),
    };
    if p.get("table").is_some_and(is_given) {
        return Ok(());
    }
    let fraction = match p.get("table_fraction") {
        Some(Value::String(f)) => f.clone(),
        _ => "cumulative".into(),
    };
    let cumulative = super::table_csv::cumulative(source, &fraction)?;
    let rows = super::table_csv::read(Path::new(&file), cumulative)?;
    let rows = rows
        .iter()
        .map(|r| Value::Array(r.iter().map(|&x| Value::Float(x)).collect()))
        .collect();
    p.insert("table".into(), Value::Array(rows));
    Ok(())
}

/// Merge `over` onto `into`: tables key by key, anything else replaced.
fn merge(into: &mut Value, over: Value) {
    match (into, over) {
        (Value::Table(a), Value::Table(b)) => {
            for (k, v) in b {
                match a.get_mut(&k) {
                    Some(slot) if slot.is_table() && v.is_table() => merge(slot, v),
                    _ => {
                        a.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

fn from_value(mut value: Value, source: &str, overrides: &[String]) -> Result<Loaded> {
    let schema = schema();
    check_keys(&mut value, &schema, "", source)?;
    for o in overrides {
        apply_override(&mut value, &schema, o, source)?;
    }
    check_keys(&mut value, &schema, "", &format!("{source} (with --set)"))?;
    inline_table(&mut value, source)?;
    let config: Config = value.clone().try_into().map_err(|e: toml::de::Error| {
        Error::input(format!("{source}: {}", e.message().replace('\n', " ")))
    })?;
    let text = toml::to_string(&value).expect("a parsed TOML value serialises");
    Ok(Loaded {
        config,
        text,
        source: source.to_string(),
    })
}

/// Check `value` against the schema: unknown keys and value types, naming the key.
/// Integers are accepted where a float is expected (`density = 2504`) and converted.
fn check_keys(value: &mut Value, schema: &Value, prefix: &str, source: &str) -> Result<()> {
    let (Value::Table(t), Value::Table(s)) = (value, schema) else {
        return Ok(());
    };
    for (k, v) in t.iter_mut() {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        let Some(sub) = s.get(k) else {
            let allowed: Vec<&str> = s.keys().map(|k| k.as_str()).collect();
            let place = if prefix.is_empty() {
                "top level".to_string()
            } else {
                format!("[{prefix}]")
            };
            return Err(Error::input(format!(
                "{source}: unknown key `{path}` (allowed in {place}: {})",
                allowed.join(", ")
            )));
        };
        if sub.is_table() {
            if !v.is_table() {
                return Err(Error::input(format!(
                    "{source}: key `{path}` must be a table ([{path}])"
                )));
            }
            check_keys(v, sub, &path, source)?;
        } else {
            check_type(v, sub, &path, source)?;
        }
    }
    Ok(())
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a number",
        Value::Boolean(_) => "true or false",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

/// The smallest value of an integer key (0 unless a key needs at least one).
fn integer_minimum(path: &str) -> i64 {
    match path {
        "particles.count" | "analysis.force_bins" | "run.checkpoint_keep" => 1,
        _ => 0,
    }
}

/// A list of any length: `run.trace_ids` (particle ids), `particles.explicit` or
/// `particles.table` (rows of numbers), the keys whose default is an empty list.
fn check_list(items: &mut [Value], path: &str, source: &str) -> Result<()> {
    for (k, item) in items.iter_mut().enumerate() {
        let row_of = match path {
            "particles.explicit" => Some("[d, x, y, z, vx, vy, vz, wx, wy, wz]"),
            "particles.table" => Some("[diameter, fraction]"),
            _ => None,
        };
        match (row_of, &mut *item) {
            (Some(_), Value::Array(row)) => {
                for x in row.iter_mut() {
                    check_type(x, &Value::Float(0.0), &format!("{path}[{k}]"), source)?;
                }
            }
            (Some(row), other) => {
                return Err(Error::input(format!(
                    "{source}: {path}: item {k} is {} ({other}), expected a row {row}",
                    kind(other)
                )))
            }
            (_, Value::Integer(i)) if *i >= 0 => {}
            (_, other) => {
                return Err(Error::input(format!(
                "{source}: {path}: item {k} is {}, expected a particle id (a whole number >= 0)",
                shown(other)
            )))
            }
        }
    }
    Ok(())
}

/// A value as a message shows it: its kind and, for simple values, the value.
fn shown(v: &Value) -> String {
    match v {
        Value::String(s) => format!("the string \"{s}\""),
        Value::Datetime(d) => format!("a date ({d})"),
        Value::Table(_) => "a table".to_string(),
        Value::Array(_) => "an array".to_string(),
        Value::Float(f) => format!("a number ({})", crate::error::num(*f)),
        other => format!("{} ({other})", kind(other)),
    }
}

fn check_type(v: &mut Value, schema: &Value, path: &str, source: &str) -> Result<()> {
    if path == "contact.tangential" && v.is_bool() {
        return Ok(()); // the switch it was before parts had names
    }
    if let (Value::Integer(i), Value::Float(_)) = (&*v, schema) {
        *v = Value::Float(*i as f64);
        return Ok(());
    }
    if let (Value::Array(items), Value::Array(proto)) = (&mut *v, schema) {
        if proto.is_empty() {
            if path == "species" || path == "pairs" {
                let tree = self::schema();
                let check = |v: &mut Value, p: &Value, at: &str| check_type(v, p, at, source);
                return super::species_keys::check_items(items, path, &tree, source, &check);
            }
            return check_list(items, path, source);
        }
        if items.len() != proto.len() {
            return Err(Error::input(format!(
                "{source}: {path}: expected an array of {} values, got {}",
                proto.len(),
                items.len()
            )));
        }
        for (item, p) in items.iter_mut().zip(proto) {
            check_type(item, p, path, source)?;
        }
        return Ok(());
    }
    if std::mem::discriminant(&*v) != std::mem::discriminant(schema) {
        return Err(Error::input(format!(
            "{source}: {path}: expected {}, got {}",
            kind(schema),
            shown(v)
        )));
    }
    if let (Value::Integer(i), Value::Integer(_)) = (&*v, schema) {
        let min = integer_minimum(path);
        if *i < min {
            return Err(Error::input(format!(
                "{source}: {path}: must be a whole number >= {min}, got {i}"
            )));
        }
    }
    Ok(())
}

/// Apply one `--set key.path=value`. The value is parsed as TOML; a bare word that is
/// not valid TOML is taken as a string (so `--set contact.model=hertz_history` works).
fn apply_override(value: &mut Value, schema: &Value, spec: &str, source: &str) -> Result<()> {
    let (key, raw) = spec.split_once('=').ok_or_else(|| {
        Error::input(format!(
            "--set {spec}: expected key.path=value, e.g. --set run.max_steps=2000"
        ))
    })?;
    let key = key.trim();
    let parts: Vec<&str> = key.split('.').collect();
    let mut s = schema;
    for (i, p) in parts.iter().enumerate() {
        if !s.is_table() {
            let here = parts[..i].join(".");
            return Err(Error::input(format!(
                "--set {key}: `{here}` is a value, not a table; set it with --set {here}=VALUE"
            )));
        }
        s = match s.get(p) {
            Some(v) => v,
            None => {
                let here = parts[..i].join(".");
                let allowed: Vec<&str> = s
                    .as_table()
                    .map(|t| t.keys().map(|k| k.as_str()).collect())
                    .unwrap_or_default();
                return Err(Error::input(format!(
                    "--set {key}: no such key{} (allowed: {})",
                    if here.is_empty() {
                        String::new()
                    } else {
                        format!(" in [{here}]")
                    },
                    allowed.join(", ")
                )));
            }
        };
    }
    if s.is_table() {
        return Err(Error::input(format!(
            "--set {key}: is a table; set one of its keys, e.g. {key}.{}",
            s.as_table()
                .and_then(|t| t.keys().next().cloned())
                .unwrap_or_default()
        )));
    }
    let raw = raw.trim();
    let parsed: Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(raw.to_string()));
    let replaced = match key {
        "particles.table" => Some("table_file"),
        "particles.table_file" => Some("table"),
        _ => None,
    };
    if let (Some(r), Some(p)) = (replaced, particles(value)) {
        p.remove(r); // the table comes from one source (see one_table_source)
    }
    let mut t = value;
    for p in &parts[..parts.len() - 1] {
        let table = t
            .as_table_mut()
            .ok_or_else(|| Error::input(format!("{source}: `{key}` is not inside a table")))?;
        t = table
            .entry(p.to_string())
            .or_insert_with(|| Value::Table(Default::default()));
    }
    t.as_table_mut()
        .ok_or_else(|| Error::input(format!("{source}: `{key}` is not inside a table")))?
        .insert(parts[parts.len() - 1].to_string(), parsed);
    Ok(())
}
