//! LIGGGHTS 3.8 `pair_style gran model hertz tangential history` (paper Eqs 13-14).
//!
//! - F_n = k_n δ - γ_n v_n, k_n = 4/3 Y* sqrt(R* δ), γ_n = -2 sqrt(5/6) β sqrt(S_n m*),
//!   S_n = 2 Y* sqrt(R* δ), β = ln e / sqrt(ln² e + π²). Not clipped at zero unless
//!   `contact.clip_normal_force` (LIGGGHTS' `limitForce`, off by default there too).
//! - ξ += v_t dt, then the component of ξ along n is removed (projection).
//! - F_t = -k_t ξ - γ_t v_t, k_t = 8 G* sqrt(R* δ), γ_t = -2 sqrt(5/6) β sqrt(k_t m*).
//! - Coulomb: if k_t |ξ| > μ_s |F_n| (F_n with its dashpot), F_t = -μ_s |F_n| ξ/|ξ| with no
//!   dashpot term in that step and ξ = -F_t / k_t.
//!
//! Against a wall the same formulas hold with R* = R_i, m* = m_i and the same Y*, G*.
//! One difference from LIGGGHTS, documented in docs/model.md: the contact-point velocity
//! uses the radii R_i, R_j (the paper's Eq 6), LIGGGHTS uses R - δ/2 (an O(δ/R) change;
//! `contact.lever_arm = "r_minus_half_overlap"` takes LIGGGHTS' choice).

use super::material::Material;
use super::{ContactForce, ContactGeom, ContactLaw, Dashpot, Vec3};

#[derive(Debug, Clone, Copy)]
pub struct HertzHistory<const TANG: bool> {
    y_eff: f64,
    g_eff: f64,
    /// -2 sqrt(5/6) β (≥ 0), zero when the dashpot is switched off.
    damp_factor: f64,
    mu_s: f64,
    /// Clip the normal contact force at zero (`contact.clip_normal_force`).
    clip: bool,
    dt: f64,
}

impl<const TANG: bool> HertzHistory<TANG> {
    pub fn new(mat: &Material, damping_on: bool, clip: bool, dt: f64) -> Self {
        HertzHistory {
            y_eff: mat.y_eff,
            g_eff: mat.g_eff,
            damp_factor: if damping_on {
                -2.0 * (5.0f64 / 6.0).sqrt() * mat.beta
            } else {
                0.0
            },
            mu_s: mat.mu_s,
            clip,
            dt,
        }
    }

    #[inline(always)]
    fn contact(&self, g: &ContactGeom, xi: &mut Vec3, dashpot: &Dashpot) -> ContactForce {
        let mut out = ContactForce::default();
        if g.gap >= 0.0 {
            if TANG {
                *xi = Vec3::zeros();
            }
            return out;
        }
        let delta = -g.gap;
        let root = (g.r_eff * delta).sqrt();
        let kn = 4.0 / 3.0 * self.y_eff * root;
        let s_n = 2.0 * self.y_eff * root;
        let gamma_n = self.damp_factor * (s_n * g.m_eff).sqrt();
        let v_n = g.v_rel.dot(&g.n);
        let scale = dashpot.scale(gamma_n);
        let mut f_n = kn * delta - scale * gamma_n * v_n;
        if self.clip && f_n < 0.0 {
            f_n = 0.0;
        }
        out.normal = f_n * g.n;
        out.normal_mag = f_n.abs();
        out.damping = gamma_n;
        if TANG {
            let v_t = g.v_rel - v_n * g.n;
            *xi += v_t * self.dt;
            *xi -= xi.dot(&g.n) * g.n;
            let kt = 8.0 * self.g_eff * root;
            let spring = kt * xi.norm();
            let limit = self.mu_s * out.normal_mag;
            if spring > limit {
                if spring > 0.0 {
                    let ft = -(limit / spring) * kt * *xi;
                    *xi = -ft / kt;
                    out.tangential = ft;
                }
            } else {
                let gamma_t = self.damp_factor * (kt * g.m_eff).sqrt();
                out.tangential = -kt * *xi - scale * gamma_t * v_t;
            }
        }
        out
    }
}

impl<const TANG: bool> ContactLaw for HertzHistory<TANG> {
    const TANGENTIAL: bool = TANG;
    const VDW: bool = false;

    fn gap_cutoff(&self) -> f64 {
        0.0
    }

    #[inline(always)]
    fn pair(&self, g: &ContactGeom, history: &mut Vec3, dashpot: &Dashpot) -> ContactForce {
        self.contact(g, history, dashpot)
    }

    #[inline(always)]
    fn wall(&self, g: &ContactGeom, history: &mut Vec3, dashpot: &Dashpot) -> ContactForce {
        self.contact(g, history, dashpot)
    }
}
