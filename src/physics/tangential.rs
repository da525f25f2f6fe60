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

use super::part::{measured_on_reference, verdict, BedFigures, Lanes, PartInfo, PartRows, Row};
use super::{Geom, PartContext, Real, Vec3, V3};

/// What a tangential part needs from the normal part of the same contact (per lane).
#[derive(Debug, Clone, Copy)]
pub struct TangentialInput<F> {
    /// Tangential relative velocity of the contact point.
    pub v_t: V3<F>,
    /// Overlap δ > 0.
    pub delta: F,
    /// sqrt(R* δ).
    pub contact_radius: F,
    /// |F_n|, the load of the Coulomb limit.
    pub f_n: F,
    /// Scale of the normal dashpot (stabilisation), applied to a tangential dashpot too.
    pub dashpot_scale: F,
}

/// A tangential part as the force loop uses it.
pub trait TangentialPart: PartInfo + PartRows + Copy + Send + Sync + 'static {
    /// False for the part that is off: the loop then skips the torque.
    const ACTIVE: bool;
    fn new(c: &PartContext) -> Self;
    /// Force on i; updates the history `h`. Per lane: branches are selects between values
    /// computed alike.
    fn force<F: Real>(
        &self,
        g: &Geom<F>,
        h: &mut Lanes<Self::History, F>,
        t: &TangentialInput<F>,
    ) -> V3<F>;
}

/// The "matters?" row of a part with sliding friction μ_s.
fn friction_row(mu_s: f64) -> Vec<Row> {
    vec![(
        "matters? tangential force".into(),
        format!(
            "force {}: μ_s = {} (sets the packing: frictionless spheres settle denser); {}",
            verdict(mu_s, 1e-3, 1e-2),
            crate::error::num(mu_s),
            measured_on_reference::TANGENTIAL
        ),
    )]
}

/// Mindlin–Deresiewicz no-slip law with history.
#[derive(Debug, Clone, Copy)]
pub struct Mindlin {
    mu_s: f64,
    xi_max_per_overlap: f64,
    dt: f64,
}

impl PartInfo for Mindlin {
    type History = Vec3;
}

impl PartRows for Mindlin {
    fn matters(&self, _: &BedFigures) -> Vec<Row> {
        friction_row(self.mu_s)
    }
}

impl TangentialPart for Mindlin {
    const ACTIVE: bool = true;

    fn new(c: &PartContext) -> Self {
        Mindlin {
            mu_s: c.material.mu_s,
            xi_max_per_overlap: c.material.xi_max_per_overlap,
            dt: c.dt,
        }
    }

    #[inline(always)]
    fn force<F: Real>(&self, g: &Geom<F>, xi: &mut V3<F>, t: &TangentialInput<F>) -> V3<F> {
        let zero = F::splat(0.0);
        let none = V3::zeros();
        // Rotate the stored displacement onto the current tangent plane, keeping its length.
        let len_old = xi.norm();
        let proj = *xi - g.n.scale(xi.dot(&g.n));
        let len_p = proj.norm();
        let rotate = len_old.gt(zero) & len_p.gt(F::splat(1e-12) * len_old);
        let x =
            V3::select(rotate, proj.scale(len_old / len_p), none) + t.v_t.scale(F::splat(self.dt));
        let xi_max = F::splat(self.xi_max_per_overlap) * t.delta;
        let len = x.norm();
        let limit = F::splat(self.mu_s) * t.f_n;
        // No displacement, or a grazing contact with no elastic range: nothing to resist.
        let idle = len.eq(zero) | xi_max.is_nan() | xi_max.le(zero);
        let dir = x.div(len);
        let slides = len.ge(xi_max);
        let s = F::splat(1.0) - len / xi_max;
        let sticking = dir.scale(-limit * (F::splat(1.0) - s * s.sqrt()));
        let force = V3::select(slides, dir.scale(-limit), sticking);
        let held = V3::select(slides, dir.scale(xi_max), x);
        *xi = V3::select(idle, V3::select(xi_max.gt(zero), x, none), held);
        V3::select(idle, none, force)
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

impl PartInfo for HistorySpring {
    type History = Vec3;
}

impl PartRows for HistorySpring {
    fn matters(&self, _: &BedFigures) -> Vec<Row> {
        friction_row(self.mu_s)
    }
}

impl TangentialPart for HistorySpring {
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
    fn force<F: Real>(&self, g: &Geom<F>, xi: &mut V3<F>, t: &TangentialInput<F>) -> V3<F> {
        let zero = F::splat(0.0);
        let x = *xi + t.v_t.scale(F::splat(self.dt));
        let x = x - g.n.scale(x.dot(&g.n));
        let kt = F::splat(8.0 * self.g_eff) * t.contact_radius;
        let spring = kt * x.norm();
        let limit = F::splat(self.mu_s) * t.f_n;
        // Coulomb: the spring is cut back to the limit (no dashpot while sliding).
        let slides = spring.gt(limit);
        let cut = slides & spring.gt(zero);
        let f_slide = x.scale(-(limit / spring) * kt);
        let gamma_t = F::splat(self.damp_factor) * (kt * g.m_eff).sqrt();
        let f_stick = x.scale(-kt) - t.v_t.scale(t.dashpot_scale * gamma_t);
        *xi = V3::select(cut, (-f_slide).div(kt), x);
        V3::select(slides, V3::select(cut, f_slide, V3::zeros()), f_stick)
    }
}

/// No tangential force (frictionless spheres).
#[derive(Debug, Clone, Copy)]
pub struct NoTangential;

impl PartInfo for NoTangential {
    type History = ();
}

impl PartRows for NoTangential {}

impl TangentialPart for NoTangential {
    const ACTIVE: bool = false;

    fn new(_: &PartContext) -> Self {
        NoTangential
    }

    #[inline(always)]
    fn force<F: Real>(&self, _: &Geom<F>, _: &mut (), _: &TangentialInput<F>) -> V3<F> {
        V3::zeros()
    }
}
