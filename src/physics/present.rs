//! The paper's "present model" (Dou, Mao & Zhang 2014, Eqs 2-7, 11-12, corrected as in
//! docs/model.md):
//!
//! - normal: F_n = (K_n δ - 1.5 γ K_n v_n) n, K_n = 4/3 Y* sqrt(R* δ)          (Eqs 2-3)
//! - tangential: Mindlin–Deresiewicz no-slip law with history ξ = ∫ v_t dt,
//!   F_t = -μ_s |F_n| (1 - (1 - |ξ|/ξ_max)^{3/2}) ξ/|ξ|, ξ_max = μ_s (2-ν)/(2-2ν) δ,
//!   sliding at |ξ| ≥ ξ_max with |F_t| = μ_s |F_n| and |ξ| held at ξ_max     (Eqs 4-7)
//! - van der Waals: Hamaker sphere–sphere / sphere–flat with h ≥ h_min and an outer
//!   gap cutoff                                                             (Eqs 11-12)
//!
//! `|F_n|` is the magnitude of the whole normal contact force of Eq 2 (elastic + dashpot),
//! as the paper defines it below Eq 7. The history vector is rotated onto the current
//! tangent plane each step, keeping its length. Rolling friction (Eq 9) is applied by the
//! engine per particle from `normal_mag`; torques (Eq 10) from `tangential`.
//! `TANG` and `VDW` are compile-time switches, so a component that is off costs nothing.

use super::material::Material;
use super::{vdw, ContactForce, ContactGeom, ContactLaw, Dashpot, Vec3};

#[derive(Debug, Clone, Copy)]
pub struct Present<const TANG: bool, const VDW: bool> {
    y_eff: f64,
    /// 1.5 γ, zero when the dashpot is switched off.
    gamma15: f64,
    mu_s: f64,
    /// Clip the normal contact force at zero (`contact.clip_normal_force`).
    clip: bool,
    xi_max_per_overlap: f64,
    hamaker: f64,
    h_min: f64,
    h_cut: f64,
    dt: f64,
}

impl<const TANG: bool, const VDW: bool> Present<TANG, VDW> {
    pub fn new(
        mat: &Material,
        damping_on: bool,
        clip: bool,
        h_min: f64,
        h_cut: f64,
        dt: f64,
    ) -> Self {
        Present {
            y_eff: mat.y_eff,
            gamma15: if damping_on { 1.5 * mat.gamma } else { 0.0 },
            mu_s: mat.mu_s,
            clip,
            xi_max_per_overlap: mat.xi_max_per_overlap,
            hamaker: mat.hamaker,
            h_min,
            h_cut: if VDW { h_cut } else { 0.0 },
            dt,
        }
    }

    #[inline(always)]
    fn contact(&self, g: &ContactGeom, history: &mut Vec3, dashpot: &Dashpot) -> ContactForce {
        let mut out = ContactForce::default();
        if g.gap >= 0.0 {
            if TANG {
                *history = Vec3::zeros();
            }
            return out;
        }
        let delta = -g.gap;
        let kn = 4.0 / 3.0 * self.y_eff * (g.r_eff * delta).sqrt();
        let v_n = g.v_rel.dot(&g.n);
        let c = self.gamma15 * kn;
        let mut f_n = kn * delta - dashpot.scale(c) * c * v_n;
        if self.clip && f_n < 0.0 {
            f_n = 0.0;
        }
        out.normal = f_n * g.n;
        out.normal_mag = f_n.abs();
        out.damping = c;
        if TANG {
            let v_t = g.v_rel - v_n * g.n;
            out.tangential = self.mindlin(g, history, v_t, delta, out.normal_mag);
        }
        out
    }

    /// Mindlin–Deresiewicz tangential force; updates ξ in place.
    #[inline(always)]
    fn mindlin(&self, g: &ContactGeom, xi: &mut Vec3, v_t: Vec3, delta: f64, f_n: f64) -> Vec3 {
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
        x += v_t * self.dt;
        let xi_max = self.xi_max_per_overlap * delta;
        let len = x.norm();
        let limit = self.mu_s * f_n;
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

impl<const TANG: bool, const VDW: bool> ContactLaw for Present<TANG, VDW> {
    const TANGENTIAL: bool = TANG;
    const VDW: bool = VDW;

    fn gap_cutoff(&self) -> f64 {
        self.h_cut
    }

    #[inline(always)]
    fn pair(&self, g: &ContactGeom, history: &mut Vec3, dashpot: &Dashpot) -> ContactForce {
        let mut out = self.contact(g, history, dashpot);
        if VDW && g.gap < self.h_cut {
            let h = g.gap.max(self.h_min);
            out.vdw = -vdw::sphere_sphere(h, g.r_i, g.r_j, self.hamaker) * g.n;
        }
        out
    }

    #[inline(always)]
    fn wall(&self, g: &ContactGeom, history: &mut Vec3, dashpot: &Dashpot) -> ContactForce {
        let mut out = self.contact(g, history, dashpot);
        if VDW && g.gap < self.h_cut {
            let h = g.gap.max(self.h_min);
            out.vdw = -vdw::sphere_wall(h, g.r_i, self.hamaker) * g.n;
        }
        out
    }
}
