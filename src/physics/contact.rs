//! What a contact does to its particles beside the law's forces: where its contact point
//! lies (the lever arm), how fast that point slides (the velocity the law reads), the
//! stability number its dashpot is scaled by, and the share of force, dashpot
//! coefficient, torque (Eq 10) and rolling load (Eq 9) each of its particles gets. The
//! force loop gathers particles into [`Body`] lanes and adds [`Share`]s; the decisions
//! are here, once for pairs and walls.

use super::{Dashpot, Forces, Real, V3};

/// A particle as a contact sees it (one contact, or one per lane).
#[derive(Debug, Clone, Copy)]
pub struct Body<F> {
    pub v: V3<F>,
    pub omega: V3<F>,
    pub radius: F,
    /// Distance from the centre to the contact point ([`lever_arm`]).
    pub lever: F,
    /// The stability number dt·Σc/m of the last step.
    pub s: F,
    pub inv_mass: F,
}

impl<F: Copy> Body<F> {
    /// What a share of the contact's force needs of the particle.
    #[inline(always)]
    pub fn arm(&self) -> Arm<F> {
        Arm {
            radius: self.radius,
            lever: self.lever,
        }
    }
}

/// Where a contact's force acts on a particle: its radius (for the rolling load) and the
/// lever arm of the contact point (for the torque).
#[derive(Debug, Clone, Copy)]
pub struct Arm<F> {
    pub radius: F,
    pub lever: F,
}

/// The lever arm of the contact point at surface gap `gap`: the radius (the paper), or
/// R - δ/2 while overlapping (LIGGGHTS 3.8, `half_overlap`).
#[inline(always)]
pub fn lever_arm<F: Real>(radius: F, gap: F, half_overlap: bool) -> F {
    // The setting as a factor on the overlap (0 adds -0.0, which leaves the radius as it
    // is), not an `if`: around an `if` the compiled pair loop branched on the overlap
    // itself, a coin toss in a dense bed (0.8 M mispredicted branches per 200 steps of
    // the settled 4500-sphere bed).
    let factor = F::splat(if half_overlap { 0.5 } else { 0.0 });
    F::select(gap.lt(F::splat(0.0)), radius + factor * gap, radius)
}

/// Velocity of i's contact point relative to j's, normal `n` from j to i:
/// (v_i - v_j) - (l_i ω_i + l_j ω_j) × n.
#[inline(always)]
pub fn pair_velocity<F: Real>(i: &Body<F>, j: &Body<F>, n: &V3<F>) -> V3<F> {
    let spin = i.omega.scale(i.lever) + j.omega.scale(j.lever);
    (i.v - j.v) - spin.cross(n)
}

/// Velocity of i's contact point relative to a flat wall at rest, normal `n` from the
/// wall to i: v_i - (ω_i × n) l_i (in this order of operations, which rounds otherwise
/// than the pair's form with a partner at rest).
#[inline(always)]
pub fn wall_velocity<F: Real>(i: &Body<F>, n: &V3<F>) -> V3<F> {
    i.v - i.omega.cross(n).scale(i.lever)
}

impl<F: Real> Dashpot<F> {
    /// The dashpot of a pair: the larger stability number and the lighter particle.
    #[inline(always)]
    pub fn of_pair(stabilise: bool, dt: f64, i: &Body<F>, j: &Body<F>) -> Dashpot<F> {
        Dashpot {
            stabilise,
            s: i.s.max(j.s),
            dt_inv_m: F::splat(dt) * i.inv_mass.max(j.inv_mass),
        }
    }
    /// The dashpot of a particle against a wall (which does not move).
    #[inline(always)]
    pub fn of_wall(stabilise: bool, dt: f64, i: &Body<F>) -> Dashpot<F> {
        Dashpot {
            stabilise,
            s: i.s,
            dt_inv_m: F::splat(dt) * i.inv_mass,
        }
    }
}

/// What a contact adds to one of its particles' sums. Subtractions are kept as additions
/// of the negated value (the same IEEE result), so that a share is added as it is.
#[derive(Debug, Clone, Copy)]
pub struct Share<F> {
    pub force: V3<F>,
    /// The dashpot coefficient c, for the stability number dt·Σc/m.
    pub damping: F,
    /// The torque of the tangential force, -l n × F_t (Eq 10).
    pub torque: V3<F>,
    /// R |F_n|, the load of rolling friction (Eq 9).
    pub rolling_load: F,
}

impl<F: Real> Forces<F> {
    /// The shares of particle i and of its partner j (None: a wall) of a contact of
    /// normal `n` (from j or the wall to i). j gets the opposite force and its own lever
    /// arm and radius; its torque has i's sign (both the force and the normal reverse).
    #[inline(always)]
    pub fn shares(
        &self,
        n: &V3<F>,
        i: &Arm<F>,
        j: Option<&Arm<F>>,
    ) -> (Share<F>, Option<Share<F>>) {
        let (total, nxf) = (self.total(), n.cross(&self.tangential));
        let share = |force: V3<F>, b: &Arm<F>| Share {
            force,
            damping: self.damping,
            torque: -nxf.scale(b.lever),
            rolling_load: b.radius * self.normal_mag,
        };
        // The force loop adds j's force as i's lane negated and does not read j's
        // `force`; shares without it (one force, one damping, a torque and load per
        // particle) compiled into a pair loop of 2.3% more instructions for Hertz
        // history and 5% for the present model, so the shares stay whole.
        (share(total, i), j.map(|j| share(-total, j)))
    }
}
