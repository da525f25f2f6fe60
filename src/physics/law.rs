//! A contact law composed of its four parts.
//!
//! The order of operations is that of every law granpack had before its parts were
//! separated, so that presets give bit-identical results: the normal force (elastic
//! minus the scaled dashpot, clipped if asked), then the tangential force from its
//! history and |F_n|, then cohesion. Out of contact (gap ≥ 0) the history is reset and
//! only cohesion acts.

use super::cohesion::CohesionPart;
use super::normal::NormalPart;
use super::rolling::RollingPart;
use super::tangential::{TangentialInput, TangentialPart};
use super::{ContactForce, ContactGeom, ContactLaw, Dashpot, PartContext, Vec3};

#[derive(Debug, Clone, Copy)]
pub struct Law<N, T, C, R> {
    pub normal: N,
    pub tangential: T,
    pub cohesion: C,
    pub rolling: R,
    /// Clip the normal contact force at zero (`contact.clip_normal_force`).
    clip: bool,
}

impl<N: NormalPart, T: TangentialPart, C: CohesionPart, R: RollingPart> Law<N, T, C, R> {
    pub fn new(c: &PartContext) -> Self {
        Law {
            normal: N::new(c),
            tangential: T::new(c),
            cohesion: C::new(c),
            rolling: R::new(c),
            clip: c.clip,
        }
    }

    /// Normal and tangential force of a contact (zero out of contact).
    #[inline(always)]
    fn contact(
        &self,
        g: &ContactGeom,
        history: &mut T::History,
        dashpot: &Dashpot,
    ) -> ContactForce {
        let mut out = ContactForce::default();
        if g.gap >= 0.0 {
            *history = Default::default();
            return out;
        }
        let delta = -g.gap;
        let nf = self.normal.force(g, delta);
        let v_n = g.v_rel.dot(&g.n);
        let scale = dashpot.scale(nf.c);
        let mut f_n = nf.elastic - scale * nf.c * v_n;
        if self.clip && f_n < 0.0 {
            f_n = 0.0;
        }
        out.normal = f_n * g.n;
        out.normal_mag = f_n.abs();
        out.damping = nf.c;
        if T::ACTIVE {
            let t = TangentialInput {
                v_t: g.v_rel - v_n * g.n,
                delta,
                contact_radius: nf.contact_radius,
                f_n: out.normal_mag,
                dashpot_scale: scale,
            };
            out.tangential = self.tangential.force(g, history, &t);
        }
        out
    }
}

impl<N: NormalPart, T: TangentialPart, C: CohesionPart, R: RollingPart> ContactLaw
    for Law<N, T, C, R>
{
    type History = T::History;
    const TANGENTIAL: bool = T::ACTIVE;
    const ROLLING: bool = R::ACTIVE;

    fn gap_cutoff(&self) -> f64 {
        self.cohesion.cutoff()
    }

    #[inline(always)]
    fn pair(&self, g: &ContactGeom, history: &mut T::History, dashpot: &Dashpot) -> ContactForce {
        let mut out = self.contact(g, history, dashpot);
        let f = self.cohesion.pair(g.gap, g.r_i, g.r_j);
        if f != 0.0 {
            out.vdw = -f * g.n;
        }
        out
    }

    #[inline(always)]
    fn wall(&self, g: &ContactGeom, history: &mut T::History, dashpot: &Dashpot) -> ContactForce {
        let mut out = self.contact(g, history, dashpot);
        let f = self.cohesion.wall(g.gap, g.r_i);
        if f != 0.0 {
            out.vdw = -f * g.n;
        }
        out
    }

    #[inline(always)]
    fn rolling_torque(&self, load: f64, omega: Vec3, inv_inertia: f64, dt: f64) -> Vec3 {
        self.rolling.torque(load, omega, inv_inertia, dt)
    }
}
