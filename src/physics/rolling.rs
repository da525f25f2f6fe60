//! Rolling parts: a torque against a particle's spin.
//!
//! - [`ConstantTorque`], the corrected Eq 9 (docs/model.md): T_r = -μ_r Σ R_i |F_n| ω̂,
//!   summed over the particle's contacts, its magnitude capped at I |ω| / dt so that it
//!   cannot reverse ω within one step.
//! - [`NoRolling`]: none; the loop then skips the rolling loads.

use super::part::{measured_on_reference, verdict, BedFigures, PartInfo, PartRows, Row};
use super::{PartContext, Vec3};

/// A rolling part as the force loop uses it. It acts per particle, on the summed loads of
/// its contacts, and so keeps no history per contact.
pub trait RollingPart: PartInfo<History = ()> + PartRows + Copy + Send + Sync + 'static {
    /// False for the part that is off: the loop then skips the loads.
    const ACTIVE: bool;
    fn new(c: &PartContext) -> Self;
    /// Torque to subtract from a particle whose contact loads sum to `load` (Σ R |F_n|).
    fn torque(&self, load: f64, omega: Vec3, inv_inertia: f64, dt: f64) -> Vec3;
}

/// Constant rolling-friction torque.
#[derive(Debug, Clone, Copy)]
pub struct ConstantTorque {
    mu_r: f64,
    /// The sliding friction, for the figures only.
    mu_s: f64,
}

impl PartInfo for ConstantTorque {
    type History = ();
    fn idle(c: &PartContext) -> Option<String> {
        let (on, mu_r) = (c.settings.switch("rolling_friction"), c.material.mu_r);
        (!(on && mu_r > 0.0)).then(|| {
            format!(
                "needs contact.rolling_friction = true and material.rolling_friction > 0 (got {on} and {})",
                crate::error::num(mu_r)
            )
        })
    }
}

impl PartRows for ConstantTorque {
    fn matters(&self, bed: &BedFigures) -> Vec<Row> {
        // A sphere rolling on a flat at the equilibrium speed stops within
        // v² · 1.4 / (2 μ_r g) (deceleration μ_r g / 1.4 under its weight).
        let v = bed.settle_speed;
        let stop = if bed.g > 0.0 {
            1.4 * v * v / (2.0 * self.mu_r * bed.g)
        } else {
            f64::INFINITY
        };
        let ratio = self.mu_r / self.mu_s.max(1e-300);
        vec![(
            "matters? rolling friction".into(),
            format!(
                "torque {}: μ_r/μ_s = {ratio:.2e} of the sliding limit, but the only torque against free rolling: a sphere rolling at {v:e} m/s stops within {:.2} diameters; {}",
                verdict(ratio, 1e-4, 1e-2),
                stop / (2.0 * bed.r),
                measured_on_reference::ROLLING
            ),
        )]
    }
}

impl RollingPart for ConstantTorque {
    const ACTIVE: bool = true;

    fn new(c: &PartContext) -> Self {
        ConstantTorque {
            mu_r: c.material.mu_r,
            mu_s: c.material.mu_s,
        }
    }

    #[inline(always)]
    fn torque(&self, load: f64, omega: Vec3, inv_inertia: f64, dt: f64) -> Vec3 {
        let wn = omega.norm();
        if load > 0.0 && wn > 0.0 {
            let full = self.mu_r * load;
            let cap = wn * inv_inertia.recip() / dt;
            full.min(cap) * (omega / wn)
        } else {
            Vec3::zeros()
        }
    }
}

/// No rolling friction.
#[derive(Debug, Clone, Copy)]
pub struct NoRolling;

impl PartInfo for NoRolling {
    type History = ();
}

impl PartRows for NoRolling {}

impl RollingPart for NoRolling {
    const ACTIVE: bool = false;
    fn new(_: &PartContext) -> Self {
        NoRolling
    }
    #[inline(always)]
    fn torque(&self, _: f64, _: Vec3, _: f64, _: f64) -> Vec3 {
        Vec3::zeros()
    }
}
