//! Cohesion parts: attraction at and beyond contact.
//!
//! - [`Hamaker`]: van der Waals forces of the corrected Eqs 11–12 (docs/model.md),
//!   sphere–sphere and sphere–flat, with the gap clamped to h ≥ h_min (also while
//!   overlapping) and zero beyond the outer cutoff h_cut.
//! - [`NoCohesion`]: none; the neighbor reach then has no cohesion range.

use super::part::{
    measured_on_reference, verdict, BadCoefficient, BedFigures, Lanes, PartInfo, PartRows, Row,
};
use super::{vdw, PartContext, Real};
use crate::error::num;

/// What the scene's checks ask of a cohesion part (built, behind `dyn`).
pub trait CohesionInfo {
    /// The attraction of two spheres at contact (N): a load contacts carry.
    fn contact_pull(&self, r_i: f64, r_j: f64) -> f64;
    /// What that pull is, for a message ("the van der Waals pull at ...").
    fn pull_cause(&self, pull: f64) -> String;
}

/// A cohesion part as the force loop uses it.
pub trait CohesionPart: PartInfo + CohesionInfo + PartRows + Copy + Send + Sync + 'static {
    /// False for the part that is off: the law then skips it.
    const ACTIVE: bool;
    fn new(c: &PartContext) -> Self;
    /// Surface gap beyond which the force is zero (0 for none).
    fn cutoff(&self) -> f64;
    /// Magnitude of the attraction between spheres at surface gap `gap` (0 beyond reach),
    /// per lane, with the part's history `h`.
    fn pair<F: Real>(&self, gap: F, r_i: F, r_j: F, h: &mut Lanes<Self::History, F>) -> F;
    /// Magnitude of the attraction of a sphere to a flat wall, per lane.
    fn wall<F: Real>(&self, gap: F, r: F, h: &mut Lanes<Self::History, F>) -> F;
}

/// Hamaker van der Waals attraction.
#[derive(Debug, Clone, Copy)]
pub struct Hamaker {
    hamaker: f64,
    h_min: f64,
    h_cut: f64,
}

impl PartInfo for Hamaker {
    type History = ();
    const COEFFICIENTS: &'static [&'static str] = &["vdw_h_min", "vdw_cutoff"];
    fn check(c: &PartContext) -> Result<(), BadCoefficient> {
        let (h_min, h_cut) = (
            c.settings.number("vdw_h_min"),
            c.settings.number("vdw_cutoff"),
        );
        for (key, v) in [("contact.vdw_h_min", h_min), ("contact.vdw_cutoff", h_cut)] {
            if !(v.is_finite() && v > 0.0) {
                return Err((key.into(), format!("must be > 0, got {}", num(v))));
            }
        }
        if h_cut <= h_min {
            return Err((
                "contact.vdw_cutoff".into(),
                format!(
                    "must exceed contact.vdw_h_min ({} <= {})",
                    num(h_cut),
                    num(h_min)
                ),
            ));
        }
        Ok(())
    }
    fn idle(c: &PartContext) -> Option<String> {
        let (on, a) = (c.settings.switch("van_der_waals"), c.material.hamaker);
        (!(on && a > 0.0)).then(|| {
            format!(
                "needs contact.van_der_waals = true and material.hamaker > 0 (got {on} and {})",
                num(a)
            )
        })
    }
}

impl CohesionInfo for Hamaker {
    fn contact_pull(&self, r_i: f64, r_j: f64) -> f64 {
        vdw::sphere_sphere(self.h_min, r_i, r_j, self.hamaker)
    }
    fn pull_cause(&self, pull: f64) -> String {
        format!(
            "the van der Waals pull at contact.vdw_h_min ({pull:.3e} N, material.hamaker = {} J)",
            num(self.hamaker)
        )
    }
}

impl PartRows for Hamaker {
    fn rows(&self, bed: &BedFigures) -> Vec<Row> {
        if bed.weight <= 0.0 {
            return Vec::new();
        }
        let (r, weight) = (bed.r, bed.weight);
        let f = self.contact_pull(r, r);
        let f_cut = vdw::sphere_sphere(self.h_cut, r, r, self.hamaker);
        vec![
            (
                "vdW Bond number (contact vdW / weight)".into(),
                format!("{:.3} ({f:.3e} N at h_min)", f / weight),
            ),
            (
                "vdW at the outer cutoff".into(),
                format!(
                    "{f_cut:.3e} N = {:.2e} of contact vdW, {:.2e} of weight",
                    f_cut / f,
                    f_cut / weight
                ),
            ),
        ]
    }
    fn matters(&self, bed: &BedFigures) -> Vec<Row> {
        let f = self.contact_pull(bed.r, bed.r);
        let bond = if bed.weight > 0.0 {
            f / bed.weight
        } else {
            f64::INFINITY
        };
        vec![(
            "matters? van der Waals".into(),
            format!(
                "force {}: pull at contact {f:.2e} N = {bond:.2} weight = {:.2} of a bottom contact's load; {}",
                verdict(bond, 1e-2, 5e-2),
                f / (bed.load + f),
                measured_on_reference::VDW
            ),
        )]
    }
}

impl CohesionPart for Hamaker {
    const ACTIVE: bool = true;

    fn new(c: &PartContext) -> Self {
        Hamaker {
            hamaker: c.material.hamaker,
            h_min: c.settings.number("vdw_h_min"),
            h_cut: c.settings.number("vdw_cutoff"),
        }
    }

    fn cutoff(&self) -> f64 {
        self.h_cut
    }

    #[inline(always)]
    fn pair<F: Real>(&self, gap: F, r_i: F, r_j: F, _: &mut ()) -> F {
        let h = gap.max(F::splat(self.h_min));
        let f = vdw::sphere_sphere(h, r_i, r_j, self.hamaker);
        F::select(gap.lt(F::splat(self.h_cut)), f, F::splat(0.0))
    }

    #[inline(always)]
    fn wall<F: Real>(&self, gap: F, r: F, _: &mut ()) -> F {
        let f = vdw::sphere_wall(gap.max(F::splat(self.h_min)), r, self.hamaker);
        F::select(gap.lt(F::splat(self.h_cut)), f, F::splat(0.0))
    }
}

/// No cohesion.
#[derive(Debug, Clone, Copy)]
pub struct NoCohesion;

impl PartInfo for NoCohesion {
    type History = ();
}

impl CohesionInfo for NoCohesion {
    fn contact_pull(&self, _: f64, _: f64) -> f64 {
        0.0
    }
    fn pull_cause(&self, _: f64) -> String {
        "no cohesion".into()
    }
}

impl PartRows for NoCohesion {}

impl CohesionPart for NoCohesion {
    const ACTIVE: bool = false;
    fn new(_: &PartContext) -> Self {
        NoCohesion
    }
    fn cutoff(&self) -> f64 {
        0.0
    }
    #[inline(always)]
    fn pair<F: Real>(&self, _: F, _: F, _: F, _: &mut ()) -> F {
        F::splat(0.0)
    }
    #[inline(always)]
    fn wall<F: Real>(&self, _: F, _: F, _: &mut ()) -> F {
        F::splat(0.0)
    }
}
