//! A contact law composed of its four parts.
//!
//! The order of operations is that of every law granpack had before its parts were
//! separated, so that presets give bit-identical results: the normal force (elastic
//! minus the scaled dashpot, clipped if asked), then the tangential force from its
//! history and |F_n|, then cohesion. Whether a contact touches is the normal part's rule
//! (for the parts so far: overlap > 0); out of contact the tangential history is reset and
//! only cohesion acts. The law's history is its parts' side by side ([`Histories`]), its
//! reach the largest of theirs.

use super::cohesion::CohesionPart;
use super::normal::NormalPart;
use super::part::{Histories, History, Lanes};
use super::rolling::RollingPart;
use super::tangential::{TangentialInput, TangentialPart};
use super::{ContactLaw, Dashpot, Forces, Geom, PartContext, Real, Vec3, V3};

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

    /// Normal and tangential force of a contact (zero out of contact), per lane.
    #[inline(always)]
    fn contact<F: Real>(
        &self,
        g: &Geom<F>,
        h: &mut Lanes<LawHistory<N, T, C>, F>,
        dashpot: &Dashpot<F>,
    ) -> Forces<F> {
        let zero = F::splat(0.0);
        let touching = self.normal.touching(g, &mut h.normal);
        let mut out = Forces::zero();
        if !F::any(touching) {
            h.tangential = T::History::zero();
            return out;
        }
        let delta = -g.gap;
        let nf = self.normal.force(g, delta, &mut h.normal);
        let v_n = g.v_rel.dot(&g.n);
        let scale = dashpot.scale(nf.c);
        let mut f_n = nf.elastic - scale * nf.c * v_n;
        if self.clip {
            f_n = F::select(f_n.lt(zero), zero, f_n);
        }
        out.normal = g.n.scale(f_n);
        out.normal_mag = f_n.abs();
        out.damping = nf.c;
        if T::ACTIVE {
            let t = TangentialInput {
                v_t: g.v_rel - g.n.scale(v_n),
                delta,
                contact_radius: nf.contact_radius,
                f_n: out.normal_mag,
                dashpot_scale: scale,
            };
            out.tangential = self.tangential.force(g, &mut h.tangential, &t);
        }
        // Lanes out of contact: they give nothing and their tangential history is reset.
        let none = V3::zeros();
        out.normal = V3::select(touching, out.normal, none);
        out.tangential = V3::select(touching, out.tangential, none);
        out.normal_mag = F::select(touching, out.normal_mag, zero);
        out.damping = F::select(touching, out.damping, zero);
        h.tangential = T::History::select::<F>(touching, h.tangential, T::History::zero());
        out
    }

    /// The attraction `f` (magnitude) along the normal, zero where there is none.
    #[inline(always)]
    fn cohesion_force<F: Real>(out: &mut Forces<F>, f: F, n: &V3<F>) {
        out.vdw = V3::select(!f.eq(F::splat(0.0)), n.scale(-f), V3::zeros());
    }
}

/// The history of a law of these parts.
pub type LawHistory<N, T, C> = Histories<
    <N as super::part::PartInfo>::History,
    <T as super::part::PartInfo>::History,
    <C as super::part::PartInfo>::History,
>;

impl<N: NormalPart, T: TangentialPart, C: CohesionPart, R: RollingPart> ContactLaw
    for Law<N, T, C, R>
{
    type History = LawHistory<N, T, C>;
    const TANGENTIAL: bool = T::ACTIVE;
    const ROLLING: bool = R::ACTIVE;

    fn gap_cutoff(&self) -> f64 {
        self.normal.reach().max(self.cohesion.cutoff())
    }

    fn rebuilt(&self, c: &PartContext) -> Self {
        Law::new(c)
    }

    // pair_lanes and wall_lanes differ only in the cohesion call; written once through a
    // closure, the Hertz-history pair loop ran 11% more instructions (callgrind), so they
    // stay apart.
    #[inline(always)]
    fn pair_lanes<F: Real>(
        &self,
        g: &Geom<F>,
        h: &mut Lanes<Self::History, F>,
        dashpot: &Dashpot<F>,
    ) -> Forces<F> {
        let mut out = self.contact(g, h, dashpot);
        if C::ACTIVE {
            Self::cohesion_force(
                &mut out,
                self.cohesion.pair(g.gap, g.r_i, g.r_j, &mut h.cohesion),
                &g.n,
            );
        }
        out
    }

    #[inline(always)]
    fn wall_lanes<F: Real>(
        &self,
        g: &Geom<F>,
        h: &mut Lanes<Self::History, F>,
        dashpot: &Dashpot<F>,
    ) -> Forces<F> {
        let mut out = self.contact(g, h, dashpot);
        if C::ACTIVE {
            Self::cohesion_force(
                &mut out,
                self.cohesion.wall(g.gap, g.r_i, &mut h.cohesion),
                &g.n,
            );
        }
        out
    }

    #[inline(always)]
    fn rolling_torque(&self, load: f64, omega: Vec3, inv_inertia: f64, dt: f64) -> Vec3 {
        self.rolling.torque(load, omega, inv_inertia, dt)
    }
}
