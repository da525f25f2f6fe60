//! Normal parts: the elastic force and dashpot along the contact normal.
//!
//! - [`HertzViscoelastic`], the paper's Eqs 2–3: F_n = K_n δ - 1.5 γ K_n v_n,
//!   K_n = 4/3 Y* sqrt(R* δ).
//! - [`HertzRestitution`], LIGGGHTS' `model hertz` (Eq 13): F_n = k_n δ - γ_n v_n,
//!   k_n = 4/3 Y* sqrt(R* δ), γ_n = -2 sqrt(5/6) β sqrt(S_n m*), S_n = 2 Y* sqrt(R* δ),
//!   β = ln e / sqrt(ln² e + π²).
//! - [`LinearSpringDashpot`], LAMMPS' `hooke` with `damping coeff_restitution`:
//!   F_n = k_n δ - c v_n, c = 2 ζ sqrt(k_n m*), ζ = -ln e / sqrt(π² + ln² e), so that a
//!   free collision lasts π/ω_d (ω_d = sqrt(k_n/m*) sqrt(1 - ζ²)) and rebounds with e.
//!
//! A part returns the elastic force and the nominal dashpot coefficient; the law scales
//! the dashpot for stability and clips (`law::Law`), so every part is integrated alike.

use super::material::Material;
use super::part::{
    measured_on_reference, BadCoefficient, BedFigures, Lanes, PartInfo, PartRows, Row,
};
use super::{Geom, PartContext, Real};
use std::f64::consts::PI;

/// Elastic force magnitude and nominal dashpot coefficient of one overlapping contact
/// (or one per lane).
#[derive(Debug, Clone, Copy)]
pub struct NormalForce<F> {
    /// k δ (N), along n.
    pub elastic: F,
    /// c (kg/s): the dashpot force is -c v_n.
    pub c: F,
    /// sqrt(R* δ), the Hertz contact radius, for the tangential part (computed once; a
    /// part that does not use it costs nothing, the compiler drops it).
    pub contact_radius: F,
}

/// Figures of a normal part for `granpack check` and the time-step check.
pub trait NormalInfo {
    /// Overlap at which the elastic force carries `load` (N).
    fn overlap_under(&self, load: f64, r_eff: f64) -> f64;
    /// Largest overlap of an undamped impact at normal speed `v`: where the elastic
    /// energy equals ½ m* v² (the dashpot only shortens it).
    fn impact_overlap(&self, m_eff: f64, v: f64, r_eff: f64) -> f64;
    /// Whether the dashpot is on.
    fn damping_on(&self) -> bool;
    /// Nominal dashpot coefficient at `overlap` (0 with the dashpot off).
    fn damping_at(&self, r_eff: f64, m_eff: f64, overlap: f64) -> f64;
    /// Damping ratio ζ of a contact at `overlap`, and what it follows from.
    fn damping_ratio(&self, r_eff: f64, m_eff: f64, overlap: f64) -> (f64, String);
    /// `granpack check` rows on the time step, for the smallest particle (radius, mass).
    fn time_step_rows(&self, dt: f64, r_min: f64, m_min: f64) -> Vec<(String, String)>;
    /// Why `dt` is too long for this law (None if it is not).
    fn time_step_error(&self, dt: f64, r_min: f64, m_min: f64) -> Option<String>;
}

/// A normal part as the force loop uses it. Besides its force it says when a contact
/// touches (and so has tangential and rolling forces) and how far beyond zero overlap it
/// acts: a part whose contacts live past zero overlap (adhesion) keeps that state in its
/// history and gives its reach.
pub trait NormalPart: PartInfo + NormalInfo + PartRows + Copy + Send + Sync + 'static {
    fn new(c: &PartContext) -> Self;
    /// Surface gap below which the part may act (0: at overlap only).
    #[inline(always)]
    fn reach(&self) -> f64 {
        0.0
    }
    /// Which lanes touch this step, the part's history updated for it. The rule of the
    /// parts so far: overlap > 0, as `!(gap >= 0)`, so that a NaN gap counts as touching
    /// (and the run's checks report it).
    #[inline(always)]
    fn touching<F: Real>(&self, g: &Geom<F>, _h: &mut Lanes<Self::History, F>) -> F::Mask {
        !g.gap.ge(F::splat(0.0))
    }
    /// Force of a contact with overlap `delta` (per lane; > 0 for the parts that act at
    /// overlap only).
    fn force<F: Real>(
        &self,
        g: &Geom<F>,
        delta: F,
        h: &mut Lanes<Self::History, F>,
    ) -> NormalForce<F>;
}

/// The damping-ratio row of `granpack check` for a normal part with its dashpot on.
fn damping_row<P: NormalInfo>(part: &P, bed: &BedFigures, measured: &str) -> Vec<Row> {
    if !part.damping_on() {
        return Vec::new();
    }
    let (zeta, what) = part.damping_ratio(0.5 * bed.r, 0.5 * bed.m, bed.overlap);
    vec![(
        "damping ratio of a contact".into(),
        format!(
            "ζ = {zeta:.3} {what} at the bottom-bed overlap {:.2e} m ({}){measured}",
            bed.overlap,
            if zeta >= 1.0 {
                "overdamped: collisions do not rebound"
            } else {
                "underdamped: collisions rebound"
            },
        ),
    )]
}

/// Overlap of a Hertz contact under `load`: load = 4/3 Y* sqrt(R*) δ^{3/2}.
fn hertz_overlap(load: f64, y_eff: f64, r_eff: f64) -> f64 {
    (load / (4.0 / 3.0 * y_eff * r_eff.sqrt())).powf(2.0 / 3.0)
}

/// Peak overlap of an elastic Hertz impact: (8/15) Y* sqrt(R*) δ^{5/2} = ½ m* v²
/// (Johnson, Contact Mechanics, 1985, §11.4).
fn hertz_impact_overlap(m_eff: f64, v: f64, y_eff: f64, r_eff: f64) -> f64 {
    (15.0 * m_eff * v * v / (16.0 * y_eff * r_eff.sqrt())).powf(0.4)
}

/// The Rayleigh-time rows and check shared by the Hertz parts.
fn rayleigh_rows(m: &Material, dt: f64, r_min: f64) -> Vec<(String, String)> {
    let t_r = m.rayleigh_time(r_min);
    vec![
        (
            "Rayleigh time (smallest particle)".into(),
            format!("{t_r:.4e} s"),
        ),
        ("dt / T_R".into(), format!("{:.4}", dt / t_r)),
    ]
}

fn rayleigh_error(m: &Material, dt: f64, r_min: f64) -> Option<String> {
    let t_r = m.rayleigh_time(r_min);
    (dt > t_r).then(|| {
        format!(
            "{dt:e} s is above the Rayleigh limit {t_r:.3e} s of the smallest particle (d = {:.3e} m); use dt <= {:.2e} s (0.2 T_R)",
            2.0 * r_min,
            0.2 * t_r
        )
    })
}

/// ζ = -ln e / sqrt(π² + ln² e): the damping ratio of a linear oscillator that rebounds
/// with restitution e.
pub fn restitution_damping_ratio(e: f64) -> f64 {
    let l = e.ln();
    -l / (PI * PI + l * l).sqrt()
}

/// The paper's Hertz contact with viscoelastic damping γ (`material.damping_time`).
#[derive(Debug, Clone, Copy)]
pub struct HertzViscoelastic {
    material: Material,
    /// The dashpot is on (`contact.normal_damping`).
    damping: bool,
    y_eff: f64,
    /// 1.5 γ, zero when the dashpot is off.
    gamma15: f64,
}

impl PartInfo for HertzViscoelastic {
    type History = ();
}

impl PartRows for HertzViscoelastic {
    fn matters(&self, bed: &BedFigures) -> Vec<Row> {
        // The measured effect is of the paper's viscoelastic dashpot.
        damping_row(self, bed, &format!("; {}", measured_on_reference::DAMPING))
    }
}

impl NormalPart for HertzViscoelastic {
    fn new(c: &PartContext) -> Self {
        HertzViscoelastic {
            material: c.material,
            damping: c.damping,
            y_eff: c.material.y_eff,
            gamma15: if c.damping {
                1.5 * c.material.gamma
            } else {
                0.0
            },
        }
    }

    #[inline(always)]
    fn force<F: Real>(&self, g: &Geom<F>, delta: F, _: &mut ()) -> NormalForce<F> {
        let root = (g.r_eff * delta).sqrt();
        let kn = F::splat(4.0 / 3.0 * self.y_eff) * root;
        NormalForce {
            elastic: kn * delta,
            c: F::splat(self.gamma15) * kn,
            contact_radius: root,
        }
    }
}

impl NormalInfo for HertzViscoelastic {
    fn overlap_under(&self, load: f64, r_eff: f64) -> f64 {
        hertz_overlap(load, self.y_eff, r_eff)
    }
    fn impact_overlap(&self, m_eff: f64, v: f64, r_eff: f64) -> f64 {
        hertz_impact_overlap(m_eff, v, self.y_eff, r_eff)
    }
    fn damping_on(&self) -> bool {
        self.damping
    }
    fn damping_at(&self, r_eff: f64, _m_eff: f64, overlap: f64) -> f64 {
        self.gamma15 * 4.0 / 3.0 * self.y_eff * (r_eff * overlap).sqrt()
    }
    fn damping_ratio(&self, r_eff: f64, m_eff: f64, overlap: f64) -> (f64, String) {
        // Tangent stiffness of Hertz dF/dδ = 2 Y* sqrt(R* δ).
        let k = 2.0 * self.y_eff * (r_eff * overlap).sqrt();
        (
            self.gamma15 / 3.0 * (k / m_eff).sqrt(),
            "(γ/2)·sqrt(k/m*)".into(),
        )
    }
    fn time_step_rows(&self, dt: f64, r_min: f64, _m_min: f64) -> Vec<(String, String)> {
        rayleigh_rows(&self.material, dt, r_min)
    }
    fn time_step_error(&self, dt: f64, r_min: f64, _m_min: f64) -> Option<String> {
        rayleigh_error(&self.material, dt, r_min)
    }
}

/// LIGGGHTS' Hertz contact with a restitution-based dashpot.
#[derive(Debug, Clone, Copy)]
pub struct HertzRestitution {
    material: Material,
    /// The dashpot is on (`contact.normal_damping`).
    damping: bool,
    y_eff: f64,
    /// -2 sqrt(5/6) β (≥ 0), zero when the dashpot is off.
    damp_factor: f64,
}

impl PartInfo for HertzRestitution {
    type History = ();
}

impl PartRows for HertzRestitution {
    fn matters(&self, bed: &BedFigures) -> Vec<Row> {
        damping_row(self, bed, "")
    }
}

impl NormalPart for HertzRestitution {
    fn new(c: &PartContext) -> Self {
        HertzRestitution {
            material: c.material,
            damping: c.damping,
            y_eff: c.material.y_eff,
            damp_factor: if c.damping {
                -2.0 * (5.0f64 / 6.0).sqrt() * c.material.beta
            } else {
                0.0
            },
        }
    }

    #[inline(always)]
    fn force<F: Real>(&self, g: &Geom<F>, delta: F, _: &mut ()) -> NormalForce<F> {
        let root = (g.r_eff * delta).sqrt();
        let kn = F::splat(4.0 / 3.0 * self.y_eff) * root;
        let s_n = F::splat(2.0 * self.y_eff) * root;
        NormalForce {
            elastic: kn * delta,
            c: F::splat(self.damp_factor) * (s_n * g.m_eff).sqrt(),
            contact_radius: root,
        }
    }
}

impl NormalInfo for HertzRestitution {
    fn overlap_under(&self, load: f64, r_eff: f64) -> f64 {
        hertz_overlap(load, self.y_eff, r_eff)
    }
    fn impact_overlap(&self, m_eff: f64, v: f64, r_eff: f64) -> f64 {
        hertz_impact_overlap(m_eff, v, self.y_eff, r_eff)
    }
    fn damping_on(&self) -> bool {
        self.damping
    }
    fn damping_at(&self, r_eff: f64, m_eff: f64, overlap: f64) -> f64 {
        let s_n = 2.0 * self.y_eff * (r_eff * overlap).sqrt();
        self.damp_factor * (s_n * m_eff).sqrt()
    }
    fn damping_ratio(&self, _r_eff: f64, _m_eff: f64, _overlap: f64) -> (f64, String) {
        (
            self.damp_factor / 2.0,
            format!("from e = {}", self.material.restitution),
        )
    }
    fn time_step_rows(&self, dt: f64, r_min: f64, _m_min: f64) -> Vec<(String, String)> {
        rayleigh_rows(&self.material, dt, r_min)
    }
    fn time_step_error(&self, dt: f64, r_min: f64, _m_min: f64) -> Option<String> {
        rayleigh_error(&self.material, dt, r_min)
    }
}

/// Linear spring–dashpot (LAMMPS `hooke`), stiffness `contact.linear_stiffness`,
/// dashpot from `material.restitution`.
#[derive(Debug, Clone, Copy)]
pub struct LinearSpringDashpot {
    material: Material,
    /// The dashpot is on (`contact.normal_damping`).
    damping: bool,
    k: f64,
    /// 2 ζ, zero when the dashpot is off.
    two_zeta: f64,
}

/// Steps a linear contact must last at least (the run is refused below).
pub const LINEAR_MIN_STEPS: f64 = 10.0;

impl LinearSpringDashpot {
    /// Duration π/ω_d of a free contact of effective mass `m_eff`.
    pub fn contact_time(&self, m_eff: f64) -> f64 {
        let zeta = self.two_zeta / 2.0;
        PI / ((self.k / m_eff).sqrt() * (1.0 - zeta * zeta).sqrt())
    }
}

impl PartInfo for LinearSpringDashpot {
    type History = ();
    const COEFFICIENTS: &'static [&'static str] = &["linear_stiffness"];
    fn check(c: &PartContext) -> Result<(), BadCoefficient> {
        let k = c.settings.number("linear_stiffness");
        if k.is_finite() && k > 0.0 {
            return Ok(());
        }
        Err((
            "contact.linear_stiffness".into(),
            format!(
                "the linear normal part needs a stiffness > 0 (N/m), got {}",
                crate::error::num(k)
            ),
        ))
    }
}

impl PartRows for LinearSpringDashpot {
    fn matters(&self, bed: &BedFigures) -> Vec<Row> {
        damping_row(self, bed, "")
    }
}

impl NormalPart for LinearSpringDashpot {
    fn new(c: &PartContext) -> Self {
        LinearSpringDashpot {
            material: c.material,
            damping: c.damping,
            k: c.settings.number("linear_stiffness"),
            two_zeta: if c.damping {
                2.0 * restitution_damping_ratio(c.material.restitution)
            } else {
                0.0
            },
        }
    }

    #[inline(always)]
    fn force<F: Real>(&self, g: &Geom<F>, delta: F, _: &mut ()) -> NormalForce<F> {
        let k = F::splat(self.k);
        NormalForce {
            elastic: k * delta,
            c: F::splat(self.two_zeta) * (k * g.m_eff).sqrt(),
            contact_radius: (g.r_eff * delta).sqrt(),
        }
    }
}

impl NormalInfo for LinearSpringDashpot {
    fn overlap_under(&self, load: f64, _r_eff: f64) -> f64 {
        load / self.k
    }
    fn impact_overlap(&self, m_eff: f64, v: f64, _r_eff: f64) -> f64 {
        v * (m_eff / self.k).sqrt()
    }
    fn damping_on(&self) -> bool {
        self.damping
    }
    fn damping_at(&self, _r_eff: f64, m_eff: f64, _overlap: f64) -> f64 {
        self.two_zeta * (self.k * m_eff).sqrt()
    }
    fn damping_ratio(&self, _r_eff: f64, _m_eff: f64, _overlap: f64) -> (f64, String) {
        (
            self.two_zeta / 2.0,
            format!("from e = {}", self.material.restitution),
        )
    }
    fn time_step_rows(&self, dt: f64, _r_min: f64, m_min: f64) -> Vec<(String, String)> {
        let t_c = self.contact_time(m_min / 2.0);
        vec![
            (
                "contact time π/ω_d (lightest pair)".into(),
                format!("{t_c:.4e} s"),
            ),
            ("dt / t_c".into(), format!("{:.4}", dt / t_c)),
        ]
    }
    fn time_step_error(&self, dt: f64, r_min: f64, m_min: f64) -> Option<String> {
        let t_c = self.contact_time(m_min / 2.0);
        (dt > t_c / LINEAR_MIN_STEPS).then(|| {
            format!(
                "{dt:e} s resolves the contact time π/ω_d = {t_c:.3e} s of the lightest pair (d = {:.3e} m) in fewer than {LINEAR_MIN_STEPS} steps; use dt <= {:.2e} s (t_c/50)",
                2.0 * r_min,
                t_c / 50.0
            )
        })
    }
}
