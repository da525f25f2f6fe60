//! What every contact part has besides its force: the context it is built from (the
//! material, the run's settings and the `[contact]` table by key), the history it keeps
//! per contact, its own checks, and its figures (`granpack check` rows, the entries of a
//! checkpoint's `physics` attribute, whether it matters in a scene).
//!
//! A part reads its coefficients from [`Settings`] by their `[contact]` key, checks them
//! itself ([`PartInfo::check`]), says when it would have no effect ([`PartInfo::idle`])
//! and lists them for the restart check ([`PartInfo::COEFFICIENTS`]): config loops over
//! the chosen parts and names none of them.

use super::lanes::{Real, F4, LANES, V3};
use super::material::Material;
use super::Vec3;

/// The history a contact keeps between steps, stored by the engine as `WIDTH` f64 per
/// contact (neighbor list, wall contacts, migration rows and checkpoints follow it). A
/// part computes with it as [`History::Of`]: the same values for one contact (`f64`) or
/// one per lane (`F4`), of any shape (a vector, a flag, several of them).
pub trait History: Copy + Default + PartialEq + std::fmt::Debug + Send + Sync + 'static {
    const WIDTH: usize;
    /// The history as the parts compute with it.
    type Of<F: Real>: Copy;
    fn load(s: &[f64]) -> Self;
    fn save(self, s: &mut [f64]);
    /// No history yet (a new contact).
    fn zero<F: Real>() -> Self::Of<F>;
    /// One contact's history as a part computes with it, and back.
    fn one(self) -> Self::Of<f64>;
    fn from_one(h: Self::Of<f64>) -> Self;
    /// Four contacts' histories as lanes, and lane `l` back.
    fn lanes(h: [Self; LANES]) -> Self::Of<F4>;
    fn lane(h: &Self::Of<F4>, l: usize) -> Self;
    /// `a` where `m` holds, else `b`, per lane.
    fn select<F: Real>(m: F::Mask, a: Self::Of<F>, b: Self::Of<F>) -> Self::Of<F>;
}

/// A part's history as it computes with it, one contact (`F = f64`) or one per lane.
pub type Lanes<H, F> = <H as History>::Of<F>;

/// No history.
impl History for () {
    const WIDTH: usize = 0;
    type Of<F: Real> = ();
    #[inline(always)]
    fn load(_: &[f64]) -> Self {}
    #[inline(always)]
    fn save(self, _: &mut [f64]) {}
    #[inline(always)]
    fn zero<F: Real>() {}
    #[inline(always)]
    fn one(self) {}
    #[inline(always)]
    fn from_one(_: ()) -> Self {}
    #[inline(always)]
    fn lanes(_: [(); LANES]) {}
    #[inline(always)]
    fn lane(_: &(), _: usize) -> Self {}
    #[inline(always)]
    fn select<F: Real>(_: F::Mask, _: (), _: ()) {}
}

/// One vector (a tangential displacement).
impl History for Vec3 {
    const WIDTH: usize = 3;
    type Of<F: Real> = V3<F>;
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        Vec3::new(s[0], s[1], s[2])
    }
    #[inline(always)]
    fn save(self, s: &mut [f64]) {
        s[..3].copy_from_slice(self.as_slice());
    }
    #[inline(always)]
    fn zero<F: Real>() -> V3<F> {
        V3::zeros()
    }
    #[inline(always)]
    fn one(self) -> V3<f64> {
        self.into()
    }
    #[inline(always)]
    fn from_one(h: V3<f64>) -> Self {
        h.into()
    }
    #[inline(always)]
    fn lanes(h: [Self; LANES]) -> V3<F4> {
        let mut v = V3::<F4>::zeros();
        for (l, h) in h.iter().enumerate() {
            v.set_lane(l, (*h).into());
        }
        v
    }
    #[inline(always)]
    fn lane(h: &V3<F4>, l: usize) -> Self {
        h.lane(l).into()
    }
    #[inline(always)]
    fn select<F: Real>(m: F::Mask, a: V3<F>, b: V3<F>) -> V3<F> {
        V3::select(m, a, b)
    }
}

/// The history of a law: its parts' histories side by side (normal, tangential,
/// cohesion), stored in that order.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Histories<N, T, C> {
    pub normal: N,
    pub tangential: T,
    pub cohesion: C,
}

impl<N: History, T: History, C: History> History for Histories<N, T, C> {
    const WIDTH: usize = N::WIDTH + T::WIDTH + C::WIDTH;
    type Of<F: Real> = Histories<N::Of<F>, T::Of<F>, C::Of<F>>;
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        let (n, rest) = s.split_at(N::WIDTH);
        let (t, c) = rest.split_at(T::WIDTH);
        Histories {
            normal: N::load(n),
            tangential: T::load(t),
            cohesion: C::load(c),
        }
    }
    #[inline(always)]
    fn save(self, s: &mut [f64]) {
        let (n, rest) = s.split_at_mut(N::WIDTH);
        let (t, c) = rest.split_at_mut(T::WIDTH);
        self.normal.save(n);
        self.tangential.save(t);
        self.cohesion.save(c);
    }
    #[inline(always)]
    fn zero<F: Real>() -> Self::Of<F> {
        Histories {
            normal: N::zero(),
            tangential: T::zero(),
            cohesion: C::zero(),
        }
    }
    #[inline(always)]
    fn one(self) -> Self::Of<f64> {
        Histories {
            normal: self.normal.one(),
            tangential: self.tangential.one(),
            cohesion: self.cohesion.one(),
        }
    }
    #[inline(always)]
    fn from_one(h: Self::Of<f64>) -> Self {
        Histories {
            normal: N::from_one(h.normal),
            tangential: T::from_one(h.tangential),
            cohesion: C::from_one(h.cohesion),
        }
    }
    #[inline(always)]
    fn lanes(h: [Self; LANES]) -> Self::Of<F4> {
        Histories {
            normal: N::lanes(h.map(|h| h.normal)),
            tangential: T::lanes(h.map(|h| h.tangential)),
            cohesion: C::lanes(h.map(|h| h.cohesion)),
        }
    }
    #[inline(always)]
    fn lane(h: &Self::Of<F4>, l: usize) -> Self {
        Histories {
            normal: N::lane(&h.normal, l),
            tangential: T::lane(&h.tangential, l),
            cohesion: C::lane(&h.cohesion, l),
        }
    }
    #[inline(always)]
    fn select<F: Real>(m: F::Mask, a: Self::Of<F>, b: Self::Of<F>) -> Self::Of<F> {
        Histories {
            normal: N::select::<F>(m, a.normal, b.normal),
            tangential: T::select::<F>(m, a.tangential, b.tangential),
            cohesion: C::select::<F>(m, a.cohesion, b.cohesion),
        }
    }
}

/// The scene's `[contact]` table as parts read it: numbers and switches by key (without
/// the table's name: `vdw_cutoff` for `contact.vdw_cutoff`). Config fills it from the
/// whole table, so that a part's new coefficient needs only its schema key.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Settings {
    numbers: Vec<(String, f64)>,
    switches: Vec<(String, bool)>,
}

impl Settings {
    /// Set (or replace) the number at `key`.
    pub fn set_number(&mut self, key: &str, v: f64) {
        match self.numbers.iter_mut().find(|(k, _)| k == key) {
            Some(e) => e.1 = v,
            None => self.numbers.push((key.to_string(), v)),
        }
    }
    /// Set (or replace) the switch at `key`.
    pub fn set_switch(&mut self, key: &str, v: bool) {
        match self.switches.iter_mut().find(|(k, _)| k == key) {
            Some(e) => e.1 = v,
            None => self.switches.push((key.to_string(), v)),
        }
    }
    /// The number at `key`. A part that asks for a key the schema does not have is a
    /// defect of the part (every part is built in the tests), so this panics naming it.
    pub fn number(&self, key: &str) -> f64 {
        match self.numbers.iter().find(|(k, _)| k == key) {
            Some(&(_, v)) => v,
            None => panic!("contact.{key}: no such number in the [contact] schema"),
        }
    }
    /// The switch at `key` (panics as [`Settings::number`]).
    pub fn switch(&self, key: &str) -> bool {
        match self.switches.iter().find(|(k, _)| k == key) {
            Some(&(_, v)) => v,
            None => panic!("contact.{key}: no such switch in the [contact] schema"),
        }
    }
}

/// What the parts of a law are built from: the scene's material, its time step, the
/// switches every part follows, and the `[contact]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct PartContext {
    pub material: Material,
    pub dt: f64,
    /// The normal dashpot (and the tangential one of the history spring) is on.
    pub damping: bool,
    /// Clip the normal contact force at zero (`contact.clip_normal_force`).
    pub clip: bool,
    pub settings: Settings,
}

/// The contexts of a scene with species: one per pair of species (numbered as
/// `config::species::pair_index`) and one per species with the walls.
#[derive(Debug, Clone)]
pub struct SpeciesContexts {
    pub species: usize,
    pub pairs: Vec<PartContext>,
    pub walls: Vec<PartContext>,
}

/// A coefficient out of range: its `[contact]` key and what is wrong and allowed.
pub type BadCoefficient = (String, String);

/// What a part says about itself before it is built: its history, the coefficients it
/// reads, whether they are valid, whether it has any effect.
pub trait PartInfo {
    /// The history it keeps per contact (`()` for none).
    type History: History;
    /// The `[contact]` keys of the coefficients it reads: its entries of the checkpoint's
    /// `physics` attribute, which a restart compares with its config.
    const COEFFICIENTS: &'static [&'static str] = &[];
    /// Its coefficients checked: the first that is out of range, if any.
    fn check(_c: &PartContext) -> Result<(), BadCoefficient> {
        Ok(())
    }
    /// Why it would have no effect in this context (a switch off, a zero coefficient): it
    /// is then replaced by its slot's `none`, or refused where the scene names it.
    fn idle(_c: &PartContext) -> Option<String> {
        None
    }
}

/// A `granpack check` row: label and value.
pub type Row = (String, String);

/// Figures of a mean particle at the bottom of the settled bed, which the parts' rows
/// about the scene are computed from.
#[derive(Debug, Clone, Copy)]
pub struct BedFigures {
    /// Mean radius and its mass.
    pub r: f64,
    pub m: f64,
    /// |g| and the weight m |g|.
    pub g: f64,
    pub weight: f64,
    /// Load of a bottom contact: the column's weight over 3 supports.
    pub load: f64,
    /// Overlap of a bottom contact under that load (with cohesion).
    pub overlap: f64,
    /// `equilibrium.max_speed`.
    pub settle_speed: f64,
}

/// What a built part reports in `granpack check`: figures of the scene (`rows`) and the
/// numbers that decide whether it can matter there (`matters`).
pub trait PartRows {
    fn rows(&self, _bed: &BedFigures) -> Vec<Row> {
        Vec::new()
    }
    fn matters(&self, _bed: &BedFigures) -> Vec<Row> {
        Vec::new()
    }
}

/// The size of a force or torque from its ratio to what it competes with, against the
/// thresholds below which it cannot matter and above which it does. The effect on the
/// bed is the measured part of a "matters?" row, not this.
pub fn verdict(ratio: f64, negligible: f64, large: f64) -> &'static str {
    if ratio < negligible {
        "negligible"
    } else if ratio >= large {
        "large"
    } else {
        "small"
    }
}

/// Measured once on the reference scene (configs/default.toml, present model, seed
/// 20140103): what switching a component off changed, against the seed scatter of the
/// scene (porosity ± 0.0013, CN ± 0.03 over 5 seeds). The control runs are in
/// docs/paper/README.md; what each switch saves in time is timed in
/// docs/speed-vs-error.md ("Model only what a scene needs").
pub mod measured_on_reference {
    pub const VDW: &str = "off on the reference scene: porosity -0.0044, CN +0.08";
    pub const ROLLING: &str =
        "off on the reference scene: porosity -0.0016, CN +0.00 (within the seed scatter)";
    pub const TANGENTIAL: &str = "off on the reference scene: porosity -0.057, CN +1.14";
    pub const DAMPING: &str = "on the reference scene (ζ 1.73) a tenth of γ (ζ 0.17) changed porosity by -0.005, Hertz History's ζ 0.015 by -0.017";
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A law's history of parts with histories of different widths: stored side by side
    /// in part order, and the same bits back through one contact and through lanes.
    #[test]
    fn histories_side_by_side_come_back_bit_for_bit() {
        type Wide = Histories<Vec3, (), Vec3>;
        assert_eq!(Wide::WIDTH, 6);
        let stored: [[f64; 6]; LANES] =
            std::array::from_fn(|l| std::array::from_fn(|c| (l * 6 + c) as f64 * 0.1 - 1.0));
        let hs = stored.map(|s| Wide::load(&s));
        let s1 = stored[1];
        assert_eq!(hs[1].normal, Vec3::new(s1[0], s1[1], s1[2]));
        assert_eq!(hs[1].cohesion, Vec3::new(s1[3], s1[4], s1[5]));
        let lanes = Wide::lanes(hs);
        for (l, s) in stored.iter().enumerate() {
            let mut back = [0.0; 6];
            Wide::lane(&lanes, l).save(&mut back);
            assert_eq!(back.map(f64::to_bits), s.map(f64::to_bits), "lane {l}");
            assert_eq!(Wide::from_one(hs[l].one()), hs[l]);
        }
        // A selected lane keeps its history, the others get the zero one.
        let mask = F4([1.0, 0.0, 1.0, 0.0]).gt(F4::splat(0.5));
        let chosen = Wide::select::<F4>(mask, lanes, Wide::zero());
        assert_eq!(Wide::lane(&chosen, 2), hs[2]);
        assert_eq!(Wide::lane(&chosen, 1), Wide::default());
    }

    #[test]
    fn settings_replace_and_name_a_missing_key() {
        let mut s = Settings::default();
        s.set_number("k", 1.0);
        s.set_number("k", 2.0);
        assert_eq!(s.number("k"), 2.0);
        let missing = std::panic::catch_unwind(|| s.number("absent"));
        assert!(missing.is_err());
    }
}
