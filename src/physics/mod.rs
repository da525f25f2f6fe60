//! Contact laws as pure functions (HOOMD's evaluator pattern).
//!
//! A law takes the geometry and kinematics of one contact ([`ContactGeom`]) and the
//! contact's own history, and returns the forces on particle `i` ([`ContactForce`]) and
//! the updated history. Laws know nothing of particle stores, neighbor lists or MPI;
//! the engine owns the loops. Torques are formed by the engine from the tangential force
//! (Eq 10), rolling friction from `normal_mag` (Eq 9), so each law stays small.

pub mod hertz_history;
pub mod material;
pub mod present;
pub mod vdw;

pub type Vec3 = nalgebra::Vector3<f64>;

/// One contact in its canonical orientation: `i` is the particle with the lower global id
/// (or the particle, against a wall), `n` points from `j` (or the wall) to `i`.
#[derive(Debug, Clone, Copy)]
pub struct ContactGeom {
    /// Unit normal from j to i.
    pub n: Vec3,
    /// Surface gap h = |D| - (R_i + R_j); negative while overlapping (δ = -h).
    pub gap: f64,
    pub r_i: f64,
    /// Radius of j; `f64::INFINITY` for a wall.
    pub r_j: f64,
    /// Effective radius R* (R_i against a wall).
    pub r_eff: f64,
    /// Effective mass m* (m_i against a wall).
    pub m_eff: f64,
    /// Velocity of i's contact point relative to j's:
    /// (v_i - v_j) - (R_i ω_i + R_j ω_j) × n.
    pub v_rel: Vec3,
}

/// Forces on particle i from one contact (j gets the negatives).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactForce {
    /// Normal contact force (elastic + dashpot).
    pub normal: Vec3,
    /// Tangential contact force (acts at the contact point: torque -R_i n × F_t).
    pub tangential: Vec3,
    /// Van der Waals force.
    pub vdw: Vec3,
    /// |F_n| of the contact, the load of rolling friction (0 when not touching).
    pub normal_mag: f64,
    /// Nominal dashpot coefficient c (kg/s) of the normal force, for the stability number.
    pub damping: f64,
}

impl ContactForce {
    /// Total force on i (normal + tangential + vdW).
    #[inline]
    pub fn total(&self) -> Vec3 {
        self.normal + self.tangential + self.vdw
    }
    /// Contact force on i (normal + tangential), the paper's "contact force".
    #[inline]
    pub fn contact(&self) -> Vec3 {
        self.normal + self.tangential
    }
}

/// How the engine wants a contact's dashpot integrated (see `engine::forces`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dashpot {
    /// Scale the dashpot so that the explicit update cannot overshoot.
    pub stabilise: bool,
    /// max(s_i, s_j): the two particles' stability numbers dt·Σc/m from the last step.
    pub s: f64,
    /// dt · max(1/m_i, 1/m_j), to include this contact's own current coefficient.
    pub dt_inv_m: f64,
}

impl Dashpot {
    /// The plain explicit dashpot.
    pub const EXPLICIT: Dashpot = Dashpot {
        stabilise: false,
        s: 0.0,
        dt_inv_m: 0.0,
    };

    /// Factor on a dashpot of nominal coefficient `c`: with s* = max(s, dt c/m), 1 while
    /// s* ≤ [`DASHPOT_LIMIT`] (the dashpot as printed, so stable contacts are untouched)
    /// and DASHPOT_LIMIT / s* above, which keeps dt·λ_max ≤ 2·DASHPOT_LIMIT = 1.
    #[inline(always)]
    pub fn scale(&self, c: f64) -> f64 {
        if self.stabilise {
            let s = self.s.max(c * self.dt_inv_m);
            if s > DASHPOT_LIMIT {
                DASHPOT_LIMIT / s
            } else {
                1.0
            }
        } else {
            1.0
        }
    }
}

/// Largest per-particle stability number dt·Σc/m the stabilised dashpot allows. By
/// Gershgorin's theorem the explicit damping update then has dt·λ ≤ 2·0.5 = 1: every
/// mode decays without changing sign, so the dashpot never overshoots (an overdamped
/// contact stops instead of rattling).
pub const DASHPOT_LIMIT: f64 = 0.5;

/// A contact law. `dashpot` says how to scale the dashpot coefficients (see [`Dashpot`]);
/// `dt` integrates the tangential history.
pub trait ContactLaw: Sync {
    /// Whether the law keeps tangential history (compiled out when false).
    const TANGENTIAL: bool;
    /// Whether the law has van der Waals forces beyond contact (compiled out when false).
    const VDW: bool;
    /// Surface gap beyond which the law gives zero force (0 = contact only).
    fn gap_cutoff(&self) -> f64;
    /// Particle–particle contact.
    fn pair(&self, g: &ContactGeom, history: &mut Vec3, dashpot: &Dashpot) -> ContactForce;
    /// Particle–flat wall contact (R* = R_i, m* = m_i).
    fn wall(&self, g: &ContactGeom, history: &mut Vec3, dashpot: &Dashpot) -> ContactForce;
}

/// Unit vector of `v`, or zero for a zero-length (or non-normalisable) vector.
#[inline]
pub fn unit_or_zero(v: &Vec3) -> Vec3 {
    let l = v.norm();
    if l > 0.0 && l.is_finite() {
        v / l
    } else {
        Vec3::zeros()
    }
}
