//! Cohesion parts: attraction at and beyond contact.
//!
//! - [`Hamaker`]: van der Waals forces of the corrected Eqs 11–12 (docs/model.md),
//!   sphere–sphere and sphere–flat, with the gap clamped to h ≥ h_min (also while
//!   overlapping) and zero beyond the outer cutoff h_cut.
//! - [`NoCohesion`]: none; the neighbor reach then has no cohesion range.

use super::{vdw, PartContext, Real};

/// A cohesion part as the force loop uses it.
pub trait CohesionPart: Copy + Send + Sync + 'static {
    /// False for the part that is off: the law then skips it.
    const ACTIVE: bool;
    fn new(c: &PartContext) -> Self;
    /// Surface gap beyond which the force is zero (0 for none).
    fn cutoff(&self) -> f64;
    /// Magnitude of the attraction between spheres at surface gap `gap` (0 beyond reach),
    /// per lane.
    fn pair<F: Real>(&self, gap: F, r_i: F, r_j: F) -> F;
    /// Magnitude of the attraction of a sphere to a flat wall, per lane.
    fn wall<F: Real>(&self, gap: F, r: F) -> F;
}

/// Hamaker van der Waals attraction.
#[derive(Debug, Clone, Copy)]
pub struct Hamaker {
    hamaker: f64,
    h_min: f64,
    h_cut: f64,
}

impl CohesionPart for Hamaker {
    const ACTIVE: bool = true;

    fn new(c: &PartContext) -> Self {
        Hamaker {
            hamaker: c.material.hamaker,
            h_min: c.vdw_h_min,
            h_cut: c.vdw_cutoff,
        }
    }

    fn cutoff(&self) -> f64 {
        self.h_cut
    }

    #[inline(always)]
    fn pair<F: Real>(&self, gap: F, r_i: F, r_j: F) -> F {
        let h = gap.max(F::splat(self.h_min));
        let f = vdw::sphere_sphere(h, r_i, r_j, self.hamaker);
        F::select(gap.lt(F::splat(self.h_cut)), f, F::splat(0.0))
    }

    #[inline(always)]
    fn wall<F: Real>(&self, gap: F, r: F) -> F {
        let f = vdw::sphere_wall(gap.max(F::splat(self.h_min)), r, self.hamaker);
        F::select(gap.lt(F::splat(self.h_cut)), f, F::splat(0.0))
    }
}

/// No cohesion.
#[derive(Debug, Clone, Copy)]
pub struct NoCohesion;

impl CohesionPart for NoCohesion {
    const ACTIVE: bool = false;
    fn new(_: &PartContext) -> Self {
        NoCohesion
    }
    fn cutoff(&self) -> f64 {
        0.0
    }
    #[inline(always)]
    fn pair<F: Real>(&self, _: F, _: F, _: F) -> F {
        F::splat(0.0)
    }
    #[inline(always)]
    fn wall<F: Real>(&self, _: F, _: F) -> F {
        F::splat(0.0)
    }
}
