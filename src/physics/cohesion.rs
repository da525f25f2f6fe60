//! Cohesion parts: attraction at and beyond contact.
//!
//! - [`Hamaker`]: van der Waals forces of the corrected Eqs 11–12 (docs/model.md),
//!   sphere–sphere and sphere–flat, with the gap clamped to h ≥ h_min (also while
//!   overlapping) and zero beyond the outer cutoff h_cut.
//! - [`NoCohesion`]: none; the neighbor reach then has no cohesion range.

use super::{vdw, PartContext};

/// A cohesion part as the force loop uses it.
pub trait CohesionPart: Copy + Send + Sync + 'static {
    fn new(c: &PartContext) -> Self;
    /// Surface gap beyond which the force is zero (0 for none).
    fn cutoff(&self) -> f64;
    /// Magnitude of the attraction between spheres at surface gap `gap` (0 beyond reach).
    fn pair(&self, gap: f64, r_i: f64, r_j: f64) -> f64;
    /// Magnitude of the attraction of a sphere to a flat wall.
    fn wall(&self, gap: f64, r: f64) -> f64;
}

/// Hamaker van der Waals attraction.
#[derive(Debug, Clone, Copy)]
pub struct Hamaker {
    hamaker: f64,
    h_min: f64,
    h_cut: f64,
}

impl CohesionPart for Hamaker {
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
    fn pair(&self, gap: f64, r_i: f64, r_j: f64) -> f64 {
        if gap < self.h_cut {
            vdw::sphere_sphere(gap.max(self.h_min), r_i, r_j, self.hamaker)
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn wall(&self, gap: f64, r: f64) -> f64 {
        if gap < self.h_cut {
            vdw::sphere_wall(gap.max(self.h_min), r, self.hamaker)
        } else {
            0.0
        }
    }
}

/// No cohesion.
#[derive(Debug, Clone, Copy)]
pub struct NoCohesion;

impl CohesionPart for NoCohesion {
    fn new(_: &PartContext) -> Self {
        NoCohesion
    }
    fn cutoff(&self) -> f64 {
        0.0
    }
    #[inline(always)]
    fn pair(&self, _: f64, _: f64, _: f64) -> f64 {
        0.0
    }
    #[inline(always)]
    fn wall(&self, _: f64, _: f64) -> f64 {
        0.0
    }
}
