//! Van der Waals attraction between spheres and between a sphere and a flat wall.
//!
//! Hamaker (1937) forces, the corrected Eq 11 of the paper (docs/model.md). The gap is
//! clamped to h ≥ h_min by the caller's law, also while overlapping. Generic over
//! [`Real`]: one gap, or one per lane.

use super::Real;

/// Magnitude of the Hamaker sphere–sphere force (attractive) at surface gap `h` > 0:
/// (Ha/6) · 64 R_i³ R_j³ (h + R_i + R_j) / [ (h² + 2R_i h + 2R_j h)² (h² + 2R_i h + 2R_j h + 4R_iR_j)² ].
#[inline(always)]
pub fn sphere_sphere<F: Real>(h: F, r_i: F, r_j: F, hamaker: f64) -> F {
    let a = h * h + F::splat(2.0) * (r_i + r_j) * h;
    let b = a + F::splat(4.0) * r_i * r_j;
    let r3 = r_i * r_i * r_i * r_j * r_j * r_j;
    F::splat(hamaker / 6.0 * 64.0) * r3 * (h + r_i + r_j) / (a * a * b * b)
}

/// Magnitude of the Hamaker sphere–flat force at gap `h` > 0: (2/3) Ha R³ / (h² (h + 2R)²).
#[inline(always)]
pub fn sphere_wall<F: Real>(h: F, r: F, hamaker: f64) -> F {
    let s = h * (h + F::splat(2.0) * r);
    F::splat(2.0 / 3.0 * hamaker) * r * r * r / (s * s)
}
