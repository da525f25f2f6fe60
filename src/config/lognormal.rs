//! The lognormal size distribution (`particles.distribution = "lognormal"`): ln d normal
//! by number, truncated to a diameter range, and what it implies (cumulative fractions by
//! number and by volume, quantiles, means).
//!
//! A measured powder is usually given by volume (laser diffraction). A lognormal by
//! volume with log-median μ_v and log-spread σ is a lognormal by number with the same σ
//! and μ_n = μ_v - 3σ² (Hatch–Choate: the volume density is d³ times the number density,
//! which shifts the normal in ln d by 3σ²). The scene stores the number form, since
//! particles are drawn one by one; the truncation [lo, hi] is a diameter range, the same
//! for both weightings.

use super::size_law::SizeLaw;

/// A lognormal by number: ln d ~ N(mu, sigma²), truncated to lo <= d <= hi (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lognormal {
    pub mu: f64,
    pub sigma: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Lognormal {
    /// The truncation in units of the standard normal z = (ln d - mu) / sigma.
    pub fn z_bounds(&self) -> (f64, f64) {
        (self.z(self.lo), self.z(self.hi))
    }

    fn z(&self, d: f64) -> f64 {
        (d.ln() - self.mu) / self.sigma
    }

    /// Mass of the standard normal between the bounds shifted by -`k`σ: the weight d^k
    /// moves a lognormal's normal in ln d by kσ² (k = 0: the fraction of draws that
    /// fall inside the truncation).
    fn inside(&self, k: f64) -> f64 {
        let (a, b) = self.z_bounds();
        let s = k * self.sigma;
        normal_cdf(b - s) - normal_cdf(a - s)
    }

    /// The fraction of draws of the untruncated normal that the truncation keeps.
    pub fn acceptance(&self) -> f64 {
        self.inside(0.0)
    }
}

impl SizeLaw for Lognormal {
    fn cdf(&self, d: f64, volume: bool) -> f64 {
        let k = if volume { 3.0 } else { 0.0 };
        let (a, _) = self.z_bounds();
        let s = k * self.sigma;
        let z = self.z(d.clamp(self.lo, self.hi));
        ((normal_cdf(z - s) - normal_cdf(a - s)) / self.inside(k)).clamp(0.0, 1.0)
    }

    fn moment(&self, k: i32) -> f64 {
        let k = k as f64;
        (k * self.mu + 0.5 * k * k * self.sigma * self.sigma).exp() * self.inside(k)
            / self.inside(0.0)
    }

    fn bounds(&self) -> (f64, f64) {
        (self.lo, self.hi)
    }
}

/// Φ(x), the standard normal's cumulative distribution (from erfc, within 1.2e-7
/// relative: for figures and checks; the draws do not use it).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// The complementary error function, by the Chebyshev fit of Numerical Recipes (2nd ed.,
/// §6.2, `erfcc`): fractional error below 1.2e-7 everywhere.
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let c = [
        -1.26551223,
        1.00002368,
        0.37409196,
        0.09678418,
        -0.18628806,
        0.27886807,
        -1.13520398,
        1.48851587,
        -0.82215223,
        0.17087277,
    ];
    let poly = c.iter().rev().fold(0.0, |acc, &ck| ck + t * acc);
    let r = t * (-z * z + poly).exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Φ by Simpson's rule on the standard normal density (independent of `erfc`).
    fn phi_by_quadrature(x: f64) -> f64 {
        let (a, n) = (-12.0f64, 200_000);
        let h = (x - a) / n as f64;
        let f = |t: f64| (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let mut s = f(a) + f(x);
        for i in 1..n {
            s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    #[test]
    fn normal_cdf_matches_quadrature() {
        for x in [-5.0, -2.5, -1.2816, -0.3, 0.0, 0.7, 1.2816, 3.0, 6.0] {
            let (got, want) = (normal_cdf(x), phi_by_quadrature(x));
            // The fit's 1.2e-7 relative error, and the quadrature's ~1e-12.
            assert!(
                (got - want).abs() <= 1.3e-7 * want.max(1e-300),
                "Φ({x}): {got} vs {want}"
            );
        }
    }

    #[test]
    fn untruncated_moments_are_the_closed_forms() {
        // Truncated at ±12σ the distribution is the lognormal to 1e-30.
        let (mu, sigma) = ((50e-6f64).ln(), 0.4f64);
        let ln = Lognormal {
            mu,
            sigma,
            lo: (mu - 12.0 * sigma).exp(),
            hi: (mu + 12.0 * sigma).exp(),
        };
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        assert!(rel(ln.moment(1), (mu + 0.5 * sigma * sigma).exp()) < 1e-9);
        assert!(rel(ln.moment(3), (3.0 * mu + 4.5 * sigma * sigma).exp()) < 1e-9);
        // Hatch–Choate: the volume median is the number median × exp(3σ²). The quantiles
        // carry Φ's 1.2e-7, divided by the density (≥ 0.17 here) and times σ.
        assert!(rel(ln.quantile(0.5, true), (mu + 3.0 * sigma * sigma).exp()) < 1e-6);
        assert!(rel(ln.quantile(0.5, false), mu.exp()) < 1e-6);
        // d90 / d50 = exp(1.2816 σ) in either weighting.
        let z90 = 1.2815515655446004;
        assert!(rel(ln.quantile(0.9, false), (mu + z90 * sigma).exp()) < 1e-6);
        assert!(
            rel(
                ln.quantile(0.9, true),
                (mu + 3.0 * sigma * sigma + z90 * sigma).exp()
            ) < 1e-6
        );
    }
}
