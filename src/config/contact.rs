//! The scene's contact law: the preset of `contact.model`, the parts a scene names
//! instead, the parts a switch or a zero coefficient leaves without effect (each part
//! says when: `PartInfo::idle`), and each part's check of its coefficients. Names and
//! "allowed:" lists come from `physics::registry`; the `[contact]` table reaches the
//! parts as [`Settings`] by key, so that no part is named here.

use super::{ContactCfg, PRESET_PART, TANGENTIAL_OFF};
use crate::error::{Error, Result};
use crate::physics::part::Settings;
use crate::physics::registry::{Cohesion, LawSpec, Normal, Rolling, Tangential};
use crate::physics::PartContext;

fn bad(source: &str, key: &str, what: impl std::fmt::Display) -> Error {
    Error::input(format!("{source}: {key}: {what}"))
}

/// `value` of part key `key`: None for "preset", else the part `parse` finds.
fn named<P>(
    source: &str,
    key: &str,
    value: &str,
    parse: fn(&str) -> Option<P>,
    allowed: String,
) -> Result<Option<P>> {
    if value == PRESET_PART {
        return Ok(None);
    }
    parse(value).map(Some).ok_or_else(|| {
        bad(
            source,
            key,
            format!("unknown part `{value}` (allowed: {PRESET_PART}, {allowed})"),
        )
    })
}

/// The law of a scene and the name its outputs carry: the preset's name when no part is
/// named, else the four part names.
pub fn law(source: &str, c: &ContactCfg, parts: &PartContext) -> Result<(LawSpec, String)> {
    let preset = LawSpec::preset(&c.model).ok_or_else(|| {
        bad(
            source,
            "contact.model",
            format!(
                "unknown model `{}` (allowed: {})",
                c.model,
                LawSpec::preset_names()
            ),
        )
    })?;
    let normal = named(
        source,
        Normal::KEY,
        &c.normal,
        Normal::parse,
        Normal::allowed(),
    )?;
    // `tangential = false` (read as "off") is a switch, not a part named by the scene.
    let switched_off = c.tangential == TANGENTIAL_OFF;
    let tangential = if switched_off {
        Some(Tangential::None)
    } else {
        named(
            source,
            Tangential::KEY,
            &c.tangential,
            Tangential::parse,
            Tangential::allowed(),
        )?
    };
    let cohesion = named(
        source,
        Cohesion::KEY,
        &c.cohesion,
        Cohesion::parse,
        Cohesion::allowed(),
    )?;
    let rolling = named(
        source,
        Rolling::KEY,
        &c.rolling,
        Rolling::parse,
        Rolling::allowed(),
    )?;
    let p = preset.parts;
    let mut spec = LawSpec {
        normal: normal.unwrap_or(p.normal),
        tangential: tangential.unwrap_or(p.tangential),
        cohesion: cohesion.unwrap_or(p.cohesion),
        rolling: rolling.unwrap_or(p.rolling),
    };
    let named = [
        normal.is_some(),
        tangential.is_some() && !switched_off,
        cohesion.is_some(),
        rolling.is_some(),
    ];
    idle_parts_off(source, parts, &mut spec, named)?;
    spec.check(parts)
        .map_err(|(key, what)| bad(source, &key, what))?;
    let name = if named.iter().any(|&n| n) {
        spec.parts_name()
    } else {
        preset.name.to_string()
    };
    Ok((spec, name))
}

/// Replace each part a switch or a zero coefficient leaves without effect by its slot's
/// `none`; a part the scene named (`named`: normal, tangential, cohesion, rolling) or one
/// whose slot has no `none` is an error instead.
fn idle_parts_off(
    source: &str,
    parts: &PartContext,
    spec: &mut LawSpec,
    named: [bool; 4],
) -> Result<()> {
    macro_rules! off_if_idle {
        ($slot:expr, $Slot:ident, $named:expr) => {
            if let Some(why) = $slot.idle(parts) {
                match $Slot::parse("none") {
                    Some(none) if !$named => $slot = none,
                    _ => {
                        return Err(bad(
                            source,
                            $Slot::KEY,
                            format!("`{}` {why}; allowed with them: none", $slot.name()),
                        ))
                    }
                }
            }
        };
    }
    off_if_idle!(spec.normal, Normal, named[0]);
    off_if_idle!(spec.tangential, Tangential, named[1]);
    off_if_idle!(spec.cohesion, Cohesion, named[2]);
    off_if_idle!(spec.rolling, Rolling, named[3]);
    Ok(())
}

/// The `[contact]` table as the parts read it: every number and switch by its key.
pub fn settings(c: &ContactCfg) -> Settings {
    let mut out = Settings::default();
    let table = toml::Value::try_from(c).expect("the [contact] schema serialises");
    for (key, v) in table.as_table().into_iter().flatten() {
        match v {
            toml::Value::Float(x) => out.set_number(key, *x),
            toml::Value::Integer(i) => out.set_number(key, *i as f64),
            toml::Value::Boolean(b) => out.set_switch(key, *b),
            _ => {}
        }
    }
    out
}
