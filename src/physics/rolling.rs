//! Rolling parts: a torque against a particle's spin.
//!
//! - [`ConstantTorque`], the corrected Eq 9 (docs/model.md): T_r = -μ_r Σ R_i |F_n| ω̂,
//!   summed over the particle's contacts, its magnitude capped at I |ω| / dt so that it
//!   cannot reverse ω within one step.
//! - [`NoRolling`]: none; the loop then skips the rolling loads.

use super::{PartContext, Vec3};

/// A rolling part as the force loop uses it.
pub trait RollingPart: Copy + Send + Sync + 'static {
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
}

impl RollingPart for ConstantTorque {
    const ACTIVE: bool = true;

    fn new(c: &PartContext) -> Self {
        ConstantTorque {
            mu_r: c.material.mu_r,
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
