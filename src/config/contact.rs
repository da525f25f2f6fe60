//! The scene's contact law: the preset of `contact.model`, the parts a scene names
//! instead, and the switches that turn a part off (`contact.tangential = false`,
//! `contact.van_der_waals`, `contact.rolling_friction`, a zero Hamaker constant or
//! rolling friction). Names and "allowed:" lists come from `physics::registry`.

use super::{ContactCfg, PRESET_PART, TANGENTIAL_OFF};
use crate::error::{Error, Result};
use crate::physics::material::Material;
use crate::physics::registry::{Cohesion, LawSpec, Normal, Rolling, Tangential};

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
pub fn law(source: &str, c: &ContactCfg, m: &Material) -> Result<(LawSpec, String)> {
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
    let any_named = normal.is_some()
        || (tangential.is_some() && !switched_off)
        || cohesion.is_some()
        || rolling.is_some();
    let p = preset.parts;
    let mut spec = LawSpec {
        normal: normal.unwrap_or(p.normal),
        tangential: tangential.unwrap_or(p.tangential),
        cohesion: cohesion.unwrap_or(p.cohesion),
        rolling: rolling.unwrap_or(p.rolling),
    };
    switches(
        source,
        c,
        m,
        &mut spec,
        cohesion.is_some(),
        rolling.is_some(),
    )?;
    if spec.normal == Normal::Linear
        && !(c.linear_stiffness.is_finite() && c.linear_stiffness > 0.0)
    {
        return Err(bad(
            source,
            "contact.linear_stiffness",
            format!(
                "the linear normal part needs a stiffness > 0 (N/m), got {}",
                crate::error::num(c.linear_stiffness)
            ),
        ));
    }
    let name = if any_named {
        spec.parts_name()
    } else {
        preset.name.to_string()
    };
    Ok((spec, name))
}

/// Turn off the parts a switch or a zero coefficient leaves without effect; a part the
/// scene named against its switch, or without its coefficient, is an error.
fn switches(
    source: &str,
    c: &ContactCfg,
    m: &Material,
    spec: &mut LawSpec,
    cohesion_named: bool,
    rolling_named: bool,
) -> Result<()> {
    if spec.cohesion == Cohesion::Hamaker && !(c.van_der_waals && m.hamaker > 0.0) {
        if cohesion_named {
            return Err(bad(
                source,
                Cohesion::KEY,
                format!(
                    "`hamaker` needs contact.van_der_waals = true and material.hamaker > 0 (got {} and {}); allowed with them: none",
                    c.van_der_waals,
                    crate::error::num(m.hamaker)
                ),
            ));
        }
        spec.cohesion = Cohesion::None;
    }
    if spec.rolling == Rolling::ConstantTorque && !(c.rolling_friction && m.mu_r > 0.0) {
        if rolling_named {
            return Err(bad(
                source,
                Rolling::KEY,
                format!(
                    "`constant_torque` needs contact.rolling_friction = true and material.rolling_friction > 0 (got {} and {}); allowed with them: none",
                    c.rolling_friction,
                    crate::error::num(m.mu_r)
                ),
            ));
        }
        spec.rolling = Rolling::None;
    }
    Ok(())
}
