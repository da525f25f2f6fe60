//! Which force components matter in a scene, from derived figures (`granpack check`).
//!
//! Each switched-on component gets the numbers that decide whether it can matter: the
//! vdW pull at contact against the weight and the load of a contact, the rolling torque
//! against the sliding-limit torque and the distance it takes to stop a rolling sphere,
//! the damping ratio of a typical contact. What switching each off did to the bed of the
//! reference scene (the paper's 50 µm monosized case) was measured once and is quoted from
//! [`measured_on_reference`] (docs/paper/README.md; the time each saves is in
//! docs/speed-vs-error.md).

use super::scene::Scene;
use crate::physics::registry::{Normal, Rolling, Tangential};
use crate::physics::vdw;
use measured_on_reference as measured;

/// Measured once on the reference scene (configs/default.toml, present model, seed
/// 20140103): what switching a component off changed, against the seed scatter of the
/// scene (porosity ± 0.0013, CN ± 0.03 over 5 seeds). The control runs are in
/// docs/paper/README.md; what each switch saves in time is timed in
/// docs/speed-vs-error.md ("Model only what a scene needs").
pub mod measured_on_reference {
    pub const VDW: &str = "off on the reference scene: porosity -0.0044, CN +0.08";
    pub const ROLLING: &str =
        "off on the reference scene: porosity -0.0016, CN +0.00 (within the seed scatter)";
    pub const TANGENTIAL: &str = "off on the reference scene: porosity -0.057, CN +1.14";
    pub const DAMPING: &str = "on the reference scene (ζ 1.73) a tenth of γ (ζ 0.17) changed porosity by -0.005, Hertz History's ζ 0.015 by -0.017";
}

/// The size of a force or torque from its ratio to what it competes with, against the
/// thresholds below which it cannot matter and above which it does. The effect on the
/// bed is the measured part of the row, not this.
fn verdict(ratio: f64, negligible: f64, large: f64) -> &'static str {
    if ratio < negligible {
        "negligible"
    } else if ratio >= large {
        "large"
    } else {
        "small"
    }
}

impl Scene {
    /// Rows for `granpack check`: per switched-on component, the figures that decide
    /// whether it matters here and what switching it off did on the reference scene.
    pub fn component_report(&self, bed_height: f64) -> Vec<(String, String)> {
        let mat = &self.material;
        let r = 0.5 * self.mean_diameter;
        let m = mat.mass(r);
        let g = self.gravity.norm();
        let weight = m * g;
        let layers = (bed_height / self.mean_diameter).max(1.0);
        // Load of a contact at the bottom of the bed: the column's weight over 3 supports.
        let load = weight * layers / 3.0;
        let (_, overlap) = self.dense_bed_stability_number(bed_height);
        let c = self.components;
        let law = self.law;
        let mut out = Vec::new();
        if self.has_vdw() {
            let f = vdw::sphere_sphere(self.parts.vdw_h_min, r, r, mat.hamaker);
            let bond = if weight > 0.0 {
                f / weight
            } else {
                f64::INFINITY
            };
            out.push((
                "matters? van der Waals".into(),
                format!(
                    "force {}: pull at contact {f:.2e} N = {bond:.2} weight = {:.2} of a bottom contact's load; {}",
                    verdict(bond, 1e-2, 5e-2),
                    f / (load + f),
                    measured::VDW
                ),
            ));
        }
        if law.rolling == Rolling::ConstantTorque {
            // A sphere rolling on a flat at the equilibrium speed stops within
            // v² · 1.4 / (2 μ_r g) (deceleration μ_r g / 1.4 under its weight).
            let v = self.eq_max_speed;
            let stop = if g > 0.0 {
                1.4 * v * v / (2.0 * mat.mu_r * g)
            } else {
                f64::INFINITY
            };
            out.push((
                "matters? rolling friction".into(),
                format!(
                    "torque {}: μ_r/μ_s = {:.2e} of the sliding limit, but the only torque against free rolling: a sphere rolling at {v:e} m/s stops within {:.2} diameters; {}",
                    verdict(mat.mu_r / mat.mu_s.max(1e-300), 1e-4, 1e-2),
                    mat.mu_r / mat.mu_s.max(1e-300),
                    stop / self.mean_diameter,
                    measured::ROLLING
                ),
            ));
        }
        if law.tangential != Tangential::None {
            out.push((
                "matters? tangential force".into(),
                format!(
                    "force {}: μ_s = {} (sets the packing: frictionless spheres settle denser); {}",
                    verdict(mat.mu_s, 1e-3, 1e-2),
                    crate::error::num(mat.mu_s),
                    measured::TANGENTIAL
                ),
            ));
        }
        if c.normal_damping {
            let (zeta, what) =
                self.law
                    .normal_info(&self.parts)
                    .damping_ratio(0.5 * r, 0.5 * m, overlap);
            // The measured effect is of the paper's viscoelastic dashpot.
            let measured = if law.normal == Normal::HertzViscoelastic {
                format!("; {}", measured::DAMPING)
            } else {
                String::new()
            };
            out.push((
                "damping ratio of a contact".into(),
                format!(
                    "ζ = {zeta:.3} {what} at the bottom-bed overlap {overlap:.2e} m ({}){measured}",
                    if zeta >= 1.0 {
                        "overdamped: collisions do not rebound"
                    } else {
                        "underdamped: collisions rebound"
                    },
                ),
            ));
        }
        out
    }
}
