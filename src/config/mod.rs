//! Scene files: the TOML schema, `--set` overrides and loading.
//!
//! This module owns the raw, user-facing configuration. Every number of a scene lives
//! here with the paper's value as its default; nothing downstream hard-codes a physical
//! parameter. Validation into typed, derived quantities is in [`scene`].
//!
//! Unknown keys are found by walking the user's TOML against the schema of the default
//! config, so the error names the full key path and the keys allowed there.

mod contact;
mod limits;
pub mod scene;

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use toml::Value;

pub use limits::checkpoint_bytes;
pub use scene::Scene;

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub run: RunCfg,
    pub particles: ParticlesCfg,
    pub material: MaterialCfg,
    #[serde(rename = "box")]
    pub domain: BoxCfg,
    pub contact: ContactCfg,
    pub neighbor: NeighborCfg,
    pub equilibrium: EquilibriumCfg,
    pub analysis: AnalysisCfg,
    pub parallel: ParallelCfg,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ParallelCfg {
    /// auto | x | y | z: the axis the box is cut into slabs along (auto: the longest
    /// horizontal axis, since the settled bed fills the bottom of the box).
    pub slab_axis: String,
    /// Slab boundaries move when a rank holds more than (1 + this) × the mean count.
    pub rebalance_tolerance: f64,
}

impl Default for ParallelCfg {
    fn default() -> Self {
        ParallelCfg {
            slab_axis: "auto".into(),
            rebalance_tolerance: 0.1,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RunCfg {
    /// Time step (s). The paper uses 2e-7 s.
    pub dt: f64,
    /// Hard limit on the number of steps.
    pub max_steps: u64,
    /// Seed of every random stream (sizes, placement).
    pub seed: u64,
    /// Steps between progress lines on rank 0 (0: every 2% of max_steps).
    pub log_every: u64,
    /// Stop at static equilibrium (criterion in `[equilibrium]`), else run max_steps.
    pub stop_at_equilibrium: bool,
    /// Gravitational acceleration vector (m/s^2).
    pub gravity: [f64; 3],
    /// Particles whose force, torque and pair history are written every step to
    /// DIR/trace.txt (exact f64 bits), for checking runs against each other.
    pub trace_ids: Vec<u64>,
    /// Write a checkpoint every this many steps (0: off) ...
    pub checkpoint_every: u64,
    /// ... and/or every this many seconds of wall time (0: off); always at the end and on
    /// SIGTERM/SIGUSR1.
    pub checkpoint_interval: f64,
    /// Checkpoints of this run kept in the output folder (the newest; at least 1).
    pub checkpoint_keep: u64,
    /// Seconds a checkpoint write may take before the run ends with exit 1 instead of
    /// hanging on a file system that stopped answering (0: wait forever).
    pub checkpoint_timeout: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ParticlesCfg {
    pub count: u64,
    /// monosized | uniform | gaussian
    pub distribution: String,
    /// Mean diameter (m).
    pub mean_diameter: f64,
    /// uniform: half-width of the diameter range; gaussian: standard deviation (m).
    pub spread: f64,
    /// uniform: diameter increment between size classes (m).
    pub diameter_step: f64,
    /// gaussian: diameters outside mean ± truncation_sigmas·σ are redrawn.
    pub truncation_sigmas: f64,
    /// Particle density (kg/m^3).
    pub density: f64,
    /// distribution = "explicit": one row per particle,
    /// [diameter, x, y, z, vx, vy, vz, wx, wy, wz] in SI units (the box is not scaled).
    pub explicit: Vec<Vec<f64>>,
    /// placement | spatial: the ids of placed spheres in the order they were drawn, or
    /// along a space-filling curve through the box (cache-friendly for large beds).
    pub numbering: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialCfg {
    pub youngs_modulus: f64,
    pub poisson_ratio: f64,
    pub restitution: f64,
    pub sliding_friction: f64,
    pub rolling_friction: f64,
    /// γ of the present model's viscoelastic damping (s).
    pub damping_time: f64,
    /// Hamaker constant (J).
    pub hamaker: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct BoxCfg {
    /// Box edge lengths (m) at `reference_diameter`.
    pub size: [f64; 3],
    /// The box is scaled by mean_diameter / reference_diameter (constant initial volume fraction).
    pub reference_diameter: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ContactCfg {
    /// A preset of the four parts (physics::registry::PRESETS): present | hertz_history
    pub model: String,
    /// The normal part, or "preset" for the model's (docs/config.md lists the parts).
    pub normal: String,
    /// The tangential part, or "preset"; true and false are kept as switches (true: the
    /// preset's part, false: none).
    #[serde(deserialize_with = "part_or_switch")]
    pub tangential: String,
    /// The cohesion part, or "preset".
    pub cohesion: String,
    /// The rolling part, or "preset".
    pub rolling: String,
    pub normal_damping: bool,
    /// Rolling friction (off: no rolling part).
    pub rolling_friction: bool,
    /// Van der Waals cohesion (off: no cohesion part).
    pub van_der_waals: bool,
    /// Minimum surface gap in the Hamaker force (m).
    pub vdw_h_min: f64,
    /// Outer cutoff of the surface gap beyond which vdW is zero (m).
    pub vdw_cutoff: f64,
    /// Stiffness k_n of the linear normal part (N/m).
    pub linear_stiffness: f64,
    /// stabilised | explicit: how the normal dashpot is integrated (docs/model.md).
    pub damping_integration: String,
    /// Particle–wall contacts (six planar walls of the particles' material).
    pub walls: bool,
    /// Clip the normal contact force (elastic + dashpot) at zero, so that the dashpot
    /// cannot pull at the end of a contact (LIGGGHTS `limitForce on`). Off: Eq 2 / Eq 13
    /// as printed.
    pub clip_normal_force: bool,
    /// radius | r_minus_half_overlap: the lever arm of the contact point in the tangential
    /// velocity and the torque (R_i, as the paper; or R_i - δ/2, as LIGGGHTS 3.8).
    pub lever_arm: String,
}

/// The word a part key takes for "the part of contact.model".
pub const PRESET_PART: &str = "preset";
/// `contact.tangential = false`: the tangential part switched off.
pub const TANGENTIAL_OFF: &str = "off";

/// `contact.tangential` as a part name, or as the switch it was before parts had names.
fn part_or_switch<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<String, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum PartOrSwitch {
        Switch(bool),
        Part(String),
    }
    Ok(match PartOrSwitch::deserialize(d)? {
        PartOrSwitch::Switch(true) => PRESET_PART.into(),
        PartOrSwitch::Switch(false) => TANGENTIAL_OFF.into(),
        PartOrSwitch::Part(p) => p,
    })
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct NeighborCfg {
    /// Verlet skin (m); lists are rebuilt when a particle moved more than skin/2.
    pub skin: f64,
    /// Owned particles per block of the force loop (a power of two); results do not
    /// depend on it.
    pub block_size: u64,
    /// Owned particles whose sums the force loop keeps in its ring (a power of two, at
    /// least `block_size`); results do not depend on it.
    pub sum_window: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EquilibriumCfg {
    /// Static when no more than `moving_fraction` of the particles are faster than
    /// `max_speed` (m/s) ...
    pub max_speed: f64,
    pub moving_fraction: f64,
    /// ... for this many consecutive steps ...
    pub hold_steps: u64,
    /// ... and at least this much time has passed (s; 0: the free-fall time from the box top).
    pub min_time: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AnalysisCfg {
    /// Contact criterion: centre distance < contact_factor·(d1+d2)/2.
    pub contact_factor: f64,
    /// Core window margin from walls, floor and free surface, in mean diameters.
    pub core_margin: f64,
    /// RDF bin width and range, in units of L.
    pub rdf_bin: f64,
    pub rdf_max: f64,
    /// Histogram bins of the force distributions.
    pub force_bins: usize,
    /// Length unit L (m), mass unit M (kg), energy unit E (J) of the paper's figures.
    pub unit_length: f64,
    pub unit_mass: f64,
    pub unit_energy: f64,
}

impl Default for RunCfg {
    fn default() -> Self {
        RunCfg {
            dt: 2e-7,
            max_steps: 400_000,
            seed: 20140103,
            log_every: 0,
            stop_at_equilibrium: true,
            gravity: [0.0, 0.0, -9.81],
            trace_ids: Vec::new(),
            checkpoint_every: 0,
            checkpoint_interval: 1800.0,
            checkpoint_keep: 2,
            checkpoint_timeout: 600.0,
        }
    }
}
impl Default for ParticlesCfg {
    fn default() -> Self {
        ParticlesCfg {
            count: 4500,
            distribution: "monosized".into(),
            mean_diameter: 50e-6,
            spread: 15e-6,
            diameter_step: 1e-6,
            truncation_sigmas: 2.0,
            density: 2504.0,
            explicit: Vec::new(),
            numbering: "placement".into(),
        }
    }
}
impl Default for MaterialCfg {
    fn default() -> Self {
        MaterialCfg {
            youngs_modulus: 1e7,
            poisson_ratio: 0.3,
            restitution: 0.95,
            sliding_friction: 0.3,
            rolling_friction: 2e-3,
            damping_time: 2e-5,
            hamaker: 6.5e-20,
        }
    }
}
impl Default for BoxCfg {
    fn default() -> Self {
        BoxCfg {
            size: [1.0e-3, 1.0e-3, 1.2e-3],
            reference_diameter: 50e-6,
        }
    }
}
impl Default for ContactCfg {
    fn default() -> Self {
        ContactCfg {
            model: "present".into(),
            normal: PRESET_PART.into(),
            tangential: PRESET_PART.into(),
            cohesion: PRESET_PART.into(),
            rolling: PRESET_PART.into(),
            normal_damping: true,
            rolling_friction: true,
            van_der_waals: true,
            vdw_h_min: 10e-9,
            vdw_cutoff: 2.5e-6,
            linear_stiffness: 10.0,
            damping_integration: "stabilised".into(),
            walls: true,
            clip_normal_force: false,
            lever_arm: "radius".into(),
        }
    }
}
impl Default for NeighborCfg {
    fn default() -> Self {
        NeighborCfg {
            skin: 10e-6,
            block_size: 1024,
            sum_window: 8192,
        }
    }
}
impl Default for EquilibriumCfg {
    fn default() -> Self {
        EquilibriumCfg {
            max_speed: 1e-3,
            moving_fraction: 0.01,
            hold_steps: 10_000,
            min_time: 0.0,
        }
    }
}
impl Default for AnalysisCfg {
    fn default() -> Self {
        AnalysisCfg {
            contact_factor: 1.01,
            core_margin: 2.0,
            rdf_bin: 0.02,
            rdf_max: 5.0,
            force_bins: 40,
            unit_length: 5e-5,
            unit_mass: 1e-10,
            unit_energy: 1e-12,
        }
    }
}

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
        crate::io::input::read_text(path, "config file", crate::io::input::MAX_CONFIG_BYTES)?;
    let mut value = parse(&text, &source)?;
    let base = value.as_table_mut().and_then(|t| t.remove("base"));
    check_keys(&mut value, &schema(), "", &source)?;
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
    merge(&mut merged, value);
    Ok(merged)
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

/// A list of any length: `run.trace_ids` (particle ids) or `particles.explicit` (rows
/// of numbers), the two keys whose default is an empty list.
fn check_list(items: &mut [Value], path: &str, source: &str) -> Result<()> {
    for (k, item) in items.iter_mut().enumerate() {
        match (path, &mut *item) {
            ("particles.explicit", Value::Array(row)) => {
                for x in row.iter_mut() {
                    check_type(x, &Value::Float(0.0), &format!("{path}[{k}]"), source)?;
                }
            }
            ("particles.explicit", other) => {
                return Err(Error::input(format!(
                    "{source}: {path}: item {k} is {} ({other}), expected a row [d, x, y, z, vx, vy, vz, wx, wy, wz]",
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
