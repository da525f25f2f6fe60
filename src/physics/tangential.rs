//! Tangential parts: the force in the tangent plane and the history it keeps.
//!
//! - [`Mindlin`], the paper's Eqs 4–7 (corrected, docs/model.md): no-slip
//!   Mindlin–Deresiewicz with history ξ = ∫ v_t dt,
//!   F_t = -μ_s |F_n| (1 - (1 - |ξ|/ξ_max)^{3/2}) ξ/|ξ|, ξ_max = μ_s (2-ν)/(2-2ν) δ,
//!   sliding at |ξ| ≥ ξ_max with |F_t| = μ_s |F_n| and |ξ| held at ξ_max. The stored ξ is
//!   rotated onto the current tangent plane each step, keeping its length.
//! - [`HistorySpring`], LIGGGHTS' `tangential history` (Eq 14): ξ += v_t dt, then its
//!   component along n is removed; F_t = -k_t ξ - γ_t v_t, k_t = 8 G* sqrt(R* δ),
//!   γ_t = -2 sqrt(5/6) β sqrt(k_t m*); Coulomb: if k_t |ξ| > μ_s |F_n|,
//!   F_t = -μ_s |F_n| ξ/|ξ| without dashpot and ξ = -F_t / k_t.
//! - [`NoTangential`]: no force, no history.

use super::{ContactGeom, History, PartContext, Vec3};

/// What a tangential part needs from the normal part of the same contact.
#[derive(Debug, Clone, Copy)]
pub struct TangentialInput {
    /// Tangential relative velocity of the contact point.
    pub v_t: Vec3,
    /// Overlap δ > 0.
    pub delta: f64,
    /// sqrt(R* δ).
    pub contact_radius: f64,
    /// |F_n|, the load of the Coulomb limit.
    pub f_n: f64,
    /// Scale of the normal dashpot (stabilisation), applied to a tangential dashpot too.
    pub dashpot_scale: f64,
}

/// A tangential part as the force loop uses it.
pub trait TangentialPart: Copy + Send + Sync + 'static {
    type History: History;
    /// False for the part that is off: the loop then skips the torque.
    const ACTIVE: bool;
    fn new(c: &PartContext) -> Self;
    /// Force on i; updates the history.
    fn force(&self, g: &ContactGeom, history: &mut Self::History, t: &TangentialInput) -> Vec3;
}

/// Mindlin–Deresiewicz no-slip law with history.
#[derive(Debug, Clone, Copy)]
pub struct Mindlin {
    mu_s: f64,
    xi_max_per_overlap: f64,
    dt: f64,
}

impl TangentialPart for Mindlin {
    type History = Vec3;
    const ACTIVE: bool = true;

    fn new(c: &PartContext) -> Self {
        Mindlin {
            mu_s: c.material.mu_s,
            xi_max_per_overlap: c.material.xi_max_per_overlap,
            dt: c.dt,
        }
    }

    #[inline(always)]
    fn force(&self, g: &ContactGeom, xi: &mut Vec3, t: &TangentialInput) -> Vec3 {
        // Rotate the stored displacement onto the current tangent plane, keeping its length.
        let len_old = xi.norm();
        let mut x = if len_old > 0.0 {
            let proj = *xi - xi.dot(&g.n) * g.n;
            let len_p = proj.norm();
            if len_p > 1e-12 * len_old {
                proj * (len_old / len_p)
            } else {
                Vec3::zeros()
            }
        } else {
            Vec3::zeros()
        };
        x += t.v_t * self.dt;
        let xi_max = self.xi_max_per_overlap * t.delta;
        let len = x.norm();
        let limit = self.mu_s * t.f_n;
        if len == 0.0 || xi_max.is_nan() || xi_max <= 0.0 {
            // No displacement, or a grazing contact with no elastic range: nothing to resist.
            *xi = if xi_max > 0.0 { x } else { Vec3::zeros() };
            return Vec3::zeros();
        }
        let dir = x / len;
        if len >= xi_max {
            *xi = dir * xi_max;
            -limit * dir
        } else {
            *xi = x;
            let s = 1.0 - len / xi_max;
            -limit * (1.0 - s * s.sqrt()) * dir
        }
    }
}

/// LIGGGHTS' history spring with dashpot and Coulomb limit.
#[derive(Debug, Clone, Copy)]
pub struct HistorySpring {
    g_eff: f64,
    /// -2 sqrt(5/6) β (≥ 0), zero when the dashpot is off.
    damp_factor: f64,
    mu_s: f64,
    dt: f64,
}

impl TangentialPart for HistorySpring {
    type History = Vec3;
    const ACTIVE: bool = true;

    fn new(c: &PartContext) -> Self {
        HistorySpring {
            g_eff: c.material.g_eff,
            damp_factor: if c.damping {
                -2.0 * (5.0f64 / 6.0).sqrt() * c.material.beta
            } else {
                0.0
            },
            mu_s: c.material.mu_s,
            dt: c.dt,
        }
    }

    #[inline(always)]
    fn force(&self, g: &ContactGeom, xi: &mut Vec3, t: &TangentialInput) -> Vec3 {
        *xi += t.v_t * self.dt;
        *xi -= xi.dot(&g.n) * g.n;
        let kt = 8.0 * self.g_eff * t.contact_radius;
        let spring = kt * xi.norm();
        let limit = self.mu_s * t.f_n;
        if spring > limit {
            if spring > 0.0 {
                let ft = -(limit / spring) * kt * *xi;
                *xi = -ft / kt;
                return ft;
            }
            Vec3::zeros()
        } else {
            let gamma_t = self.damp_factor * (kt * g.m_eff).sqrt();
            -kt * *xi - t.dashpot_scale * gamma_t * t.v_t
        }
    }
}

/// No tangential force (frictionless spheres).
#[derive(Debug, Clone, Copy)]
pub struct NoTangential;

impl TangentialPart for NoTangential {
    type History = ();
    const ACTIVE: bool = false;

    fn new(_: &PartContext) -> Self {
        NoTangential
    }

    #[inline(always)]
    fn force(&self, _: &ContactGeom, _: &mut (), _: &TangentialInput) -> Vec3 {
        Vec3::zeros()
    }
}
