//! Material constants and the quantities derived from them once per scene.
//!
//! Particles and walls share one material (Table 1) unless a scene has species. Mixing
//! rules for identical materials: Y* = Y / (2 (1 - ν²)), G* = Y / (4 (2 - ν)(1 + ν))
//! (docs/model.md); for two materials [`Material::pair`].

use std::f64::consts::PI;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    pub density: f64,
    pub youngs: f64,
    pub poisson: f64,
    pub restitution: f64,
    pub mu_s: f64,
    pub mu_r: f64,
    /// γ of the present model (s).
    pub gamma: f64,
    pub hamaker: f64,
    /// Y* = Y / (2(1-ν²)).
    pub y_eff: f64,
    /// G* = Y / (4(2-ν)(1+ν)).
    pub g_eff: f64,
    /// β = ln e / sqrt(ln² e + π²) (≤ 0).
    pub beta: f64,
    /// ξ_max / δ = μ_s (2-ν) / (2-2ν) (Eq 5).
    pub xi_max_per_overlap: f64,
    /// Shear modulus G = Y / (2(1+ν)).
    pub shear: f64,
}

/// The constants a material is given (Table 1); [`Material::new`] derives the rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constants {
    pub density: f64,
    pub youngs: f64,
    pub poisson: f64,
    pub restitution: f64,
    pub mu_s: f64,
    pub mu_r: f64,
    /// γ of the present model (s).
    pub gamma: f64,
    pub hamaker: f64,
}

/// The coefficients a pair of bodies is given instead of its mixing rule (None: mixed).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairGiven {
    pub restitution: Option<f64>,
    pub mu_s: Option<f64>,
    pub mu_r: Option<f64>,
    pub gamma: Option<f64>,
    pub hamaker: Option<f64>,
}

impl Material {
    pub fn new(c: Constants) -> Material {
        let Constants {
            density,
            youngs,
            poisson,
            restitution,
            mu_s,
            mu_r,
            gamma,
            hamaker,
        } = c;
        let ln_e = restitution.ln();
        Material {
            density,
            youngs,
            poisson,
            restitution,
            mu_s,
            mu_r,
            gamma,
            hamaker,
            y_eff: youngs / (2.0 * (1.0 - poisson * poisson)),
            g_eff: youngs / (4.0 * (2.0 - poisson) * (1.0 + poisson)),
            beta: ln_e / (ln_e * ln_e + PI * PI).sqrt(),
            xi_max_per_overlap: mu_s * (2.0 - poisson) / (2.0 - 2.0 * poisson),
            shear: youngs / (2.0 * (1.0 + poisson)),
        }
    }

    /// The material of a contact between bodies of constants `a` and `b` (two species,
    /// or a species and the walls): the effective moduli of both (Hertz and Mindlin for
    /// dissimilar bodies, as LIGGGHTS and LAMMPS mix them),
    ///   1/Y* = (1-ν_a²)/Y_a + (1-ν_b²)/Y_b,
    ///   1/G* = 2(2-ν_a)(1+ν_a)/Y_a + 2(2-ν_b)(1+ν_b)/Y_b,
    ///   ξ_max/δ = μ_s Y* / (4 G*)  (= μ_s (2-ν)/(2-2ν) for one material),
    /// and the pair's coefficients: those of `given`, else the geometric mean of the two
    /// bodies' (LAMMPS' mixing rule; for the Hamaker constant the combining relation
    /// A_ab = sqrt(A_a A_b)). Identical constants give [`Material::new`] exactly. The
    /// density, modulus and Poisson ratio kept are `a`'s (the Rayleigh time is a body's).
    pub fn pair(a: &Constants, b: &Constants, given: &PairGiven) -> Material {
        let mix =
            |x: f64, y: f64, g: Option<f64>| g.unwrap_or(if x == y { x } else { (x * y).sqrt() });
        let c = Constants {
            restitution: mix(a.restitution, b.restitution, given.restitution),
            mu_s: mix(a.mu_s, b.mu_s, given.mu_s),
            mu_r: mix(a.mu_r, b.mu_r, given.mu_r),
            gamma: mix(a.gamma, b.gamma, given.gamma),
            hamaker: mix(a.hamaker, b.hamaker, given.hamaker),
            ..*a
        };
        let mut m = Material::new(c);
        if (a.youngs, a.poisson) != (b.youngs, b.poisson) {
            let nu = |c: &Constants| c.poisson;
            m.y_eff = 1.0 / ((1.0 - nu(a) * nu(a)) / a.youngs + (1.0 - nu(b) * nu(b)) / b.youngs);
            m.g_eff = 1.0
                / (2.0 * (2.0 - nu(a)) * (1.0 + nu(a)) / a.youngs
                    + 2.0 * (2.0 - nu(b)) * (1.0 + nu(b)) / b.youngs);
            m.xi_max_per_overlap = m.mu_s * m.y_eff / (4.0 * m.g_eff);
        }
        m
    }

    /// Mass of a sphere of `radius`.
    pub fn mass(&self, radius: f64) -> f64 {
        4.0 / 3.0 * PI * radius.powi(3) * self.density
    }

    /// Rayleigh time T_R = π R sqrt(ρ/G) / (0.1631 ν + 0.8766).
    pub fn rayleigh_time(&self, radius: f64) -> f64 {
        PI * radius * (self.density / self.shear).sqrt() / (0.1631 * self.poisson + 0.8766)
    }
}

/// Moment of inertia 0.4 m r² of a solid sphere of mass `m` and radius `r`.
#[inline]
pub fn sphere_inertia(m: f64, r: f64) -> f64 {
    0.4 * m * r * r
}

/// Kinetic energy of a solid sphere: ½ m |v|² + ½ I |ω|², from |v|² and |ω|².
#[inline]
pub fn sphere_kinetic_energy(m: f64, r: f64, v2: f64, w2: f64) -> f64 {
    0.5 * m * v2 + 0.5 * sphere_inertia(m, r) * w2
}
