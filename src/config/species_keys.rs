//! The keys of `[[species]]` and `[[pairs]]` items, checked as the rest of a config is
//! (unknown keys and value types, naming the item and key): a species may set the size
//! keys of `[particles]` and any key of `[material]`; a pair its species and the
//! coefficients that have a mixing rule.

use crate::error::{Error, Result};
use toml::Value;

/// The `[particles]` keys a species may set: its sizes and density. The count is the
/// scene's (split by the fractions), and how the bed starts is the scene's too.
pub const SPECIES_PARTICLE_KEYS: &[&str] = &[
    "distribution",
    "mean_diameter",
    "spread",
    "diameter_step",
    "truncation_sigmas",
    "median_diameter",
    "geometric_std",
    "d10",
    "d50",
    "d90",
    "weighting",
    "table",
    "table_fraction",
    "min_diameter",
    "max_diameter",
    "density",
];

/// The coefficients a `[[pairs]]` item may give (numbers).
pub const PAIR_KEYS: &[&str] = &[
    "restitution",
    "sliding_friction",
    "rolling_friction",
    "damping_time",
    "hamaker",
];

/// Check the items of `species` or `pairs` (`path`) against the schema's `[particles]`
/// and `[material]` tables; `check` checks one value against its schema value.
pub(super) fn check_items(
    items: &mut [Value],
    path: &str,
    schema: &Value,
    source: &str,
    check: &dyn Fn(&mut Value, &Value, &str) -> Result<()>,
) -> Result<()> {
    for (k, item) in items.iter_mut().enumerate() {
        let at = format!("{path}[{k}]");
        let Value::Table(t) = item else {
            return Err(Error::input(format!(
                "{source}: {at}: expected a table ([[{path}]]), got {}",
                item.type_str()
            )));
        };
        for (key, v) in t.iter_mut() {
            let key_path = format!("{at}.{key}");
            let proto = match (path, key.as_str()) {
                ("species", "name") => Value::String(String::new()),
                ("species", "fraction" | "mass_fraction") => Value::Float(0.0),
                ("species", "particles" | "material") => {
                    let allowed: Vec<&str> = if key == "particles" {
                        SPECIES_PARTICLE_KEYS.to_vec()
                    } else {
                        table_keys(schema, "material")
                    };
                    sub_table(v, key, &key_path, schema, &allowed, source, check)?;
                    continue;
                }
                ("pairs", "species") => {
                    pair_names(v, &key_path, source)?;
                    continue;
                }
                ("pairs", c) if PAIR_KEYS.contains(&c) => Value::Float(0.0),
                _ => {
                    let allowed: &[&str] = if path == "species" {
                        &["name", "fraction", "mass_fraction", "particles", "material"]
                    } else {
                        &[
                            "species",
                            "restitution",
                            "sliding_friction",
                            "rolling_friction",
                            "damping_time",
                            "hamaker",
                        ]
                    };
                    return Err(Error::input(format!(
                        "{source}: unknown key `{key_path}` (allowed in [[{path}]]: {})",
                        allowed.join(", ")
                    )));
                }
            };
            check(v, &proto, &key_path)?;
        }
    }
    Ok(())
}

fn table_keys<'a>(schema: &'a Value, table: &str) -> Vec<&'a str> {
    schema
        .get(table)
        .and_then(Value::as_table)
        .map(|t| t.keys().map(String::as_str).collect())
        .unwrap_or_default()
}

/// A species' `particles` or `material` table: keys of `allowed`, each checked against
/// the schema's value for the same key of the top-level table.
fn sub_table(
    v: &mut Value,
    table: &str,
    path: &str,
    schema: &Value,
    allowed: &[&str],
    source: &str,
    check: &dyn Fn(&mut Value, &Value, &str) -> Result<()>,
) -> Result<()> {
    let Value::Table(t) = v else {
        return Err(Error::input(format!(
            "{source}: {path}: expected a table of [{table}] keys, got {}",
            v.type_str()
        )));
    };
    for (key, value) in t.iter_mut() {
        let proto = schema.get(table).and_then(|s| s.get(key));
        match proto {
            Some(p) if allowed.contains(&key.as_str()) => {
                check(value, p, &format!("{path}.{key}"))?
            }
            _ => {
                return Err(Error::input(format!(
                    "{source}: unknown key `{path}.{key}` (a species may set: {})",
                    allowed.join(", ")
                )))
            }
        }
    }
    Ok(())
}

fn pair_names(v: &Value, path: &str, source: &str) -> Result<()> {
    match v {
        Value::Array(a) if a.len() == 2 && a.iter().all(Value::is_str) => Ok(()),
        _ => Err(Error::input(format!(
            "{source}: {path}: expected two species names, e.g. [\"coarse\", \"fine\"] or [\"coarse\", \"wall\"]"
        ))),
    }
}
