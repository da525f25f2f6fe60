//! The one table of contact-law parts and presets.
//!
//! Each slot (normal, tangential, cohesion, rolling) lists its parts once, in
//! [`parts!`]: the name a scene uses, the type that implements it and one line of
//! documentation. Parsing, the "allowed:" lists of error messages, `granpack check`, the
//! parts list of docs/config.md ([`markdown`]) and the choice of the compiled force loop
//! ([`build`]) all come from these lists. [`build`] turns a [`LawSpec`] into a
//! [`Law`] of the chosen types and hands it to a [`LawUser`]: one monomorphised kernel
//! per combination, no dynamic dispatch per pair.

use super::cohesion::{CohesionInfo, CohesionPart, Hamaker, NoCohesion};
use super::law::Law;
use super::normal::{
    HertzRestitution, HertzViscoelastic, LinearSpringDashpot, NormalInfo, NormalPart,
};
use super::part::{BadCoefficient, BedFigures, PartInfo, PartRows, Row};
use super::rolling::{ConstantTorque, NoRolling, RollingPart};
use super::tangential::{HistorySpring, Mindlin, NoTangential, TangentialPart};
use super::{ContactLaw, History, PartContext};
use std::marker::PhantomData;

/// Something made from a law of statically known type (the engine's force kernel).
pub trait LawUser {
    type Output;
    fn make<L: ContactLaw>(law: L) -> Self::Output;
}

macro_rules! parts {
    ($(#[doc = $sdoc:literal])* $Slot:ident: $Part:ident, $Visitor:ident, key $key:literal {
        $( $Variant:ident => $Ty:ty, $name:literal, $doc:literal; )*
    }) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $Slot { $($Variant),* }

        /// A step of [`build`] that receives the part of this slot.
        pub trait $Visitor {
            type Output;
            fn visit<P: $Part>(self, part: P) -> Self::Output;
        }

        impl $Slot {
            pub const ALL: &'static [$Slot] = &[$($Slot::$Variant),*];
            /// The scene key that names this slot's part.
            pub const KEY: &'static str = $key;
            pub fn name(self) -> &'static str {
                match self { $($Slot::$Variant => $name),* }
            }
            pub fn doc(self) -> &'static str {
                match self { $($Slot::$Variant => $doc),* }
            }
            pub fn parse(s: &str) -> Option<$Slot> {
                Self::ALL.iter().copied().find(|p| p.name() == s)
            }
            /// The names, for "allowed:" lists.
            pub fn allowed() -> String {
                Self::ALL.iter().map(|p| p.name()).collect::<Vec<_>>().join(", ")
            }
            /// Hand the part, built from `c`, to `v` (compiled for each part).
            pub fn with<V: $Visitor>(self, c: &PartContext, v: V) -> V::Output {
                match self { $($Slot::$Variant => v.visit(<$Ty as $Part>::new(c))),* }
            }
            /// History values per contact the part keeps.
            pub fn history_width(self) -> usize {
                match self {
                    $($Slot::$Variant => <<$Ty as PartInfo>::History as History>::WIDTH),*
                }
            }
            /// The `[contact]` keys of the part's coefficients.
            pub fn coefficients(self) -> &'static [&'static str] {
                match self { $($Slot::$Variant => <$Ty as PartInfo>::COEFFICIENTS),* }
            }
            /// The part's check of its coefficients in `c`.
            pub fn check(self, c: &PartContext) -> Result<(), BadCoefficient> {
                match self { $($Slot::$Variant => <$Ty as PartInfo>::check(c)),* }
            }
            /// Why the part would have no effect in `c`, if so.
            pub fn idle(self, c: &PartContext) -> Option<String> {
                match self { $($Slot::$Variant => <$Ty as PartInfo>::idle(c)),* }
            }
            /// The part built from `c`, for its `granpack check` rows.
            pub fn rows_of(self, c: &PartContext) -> Box<dyn PartRows> {
                match self { $($Slot::$Variant => Box::new(<$Ty as $Part>::new(c))),* }
            }
        }
    };
}

parts! {
    /// Normal parts (`contact.normal`).
    Normal: NormalPart, NormalVisitor, key "contact.normal" {
        HertzViscoelastic => HertzViscoelastic, "hertz_viscoelastic",
            "Hertz with viscoelastic damping γ (paper Eqs 2–3): F_n = K_n δ - 1.5 γ K_n v_n, K_n = 4/3 Y* sqrt(R* δ)";
        HertzRestitution => HertzRestitution, "hertz_restitution",
            "Hertz with restitution-based damping (LIGGGHTS `model hertz`, Eq 13): γ_n = -2 sqrt(5/6) β sqrt(2 Y* sqrt(R* δ) m*)";
        Linear => LinearSpringDashpot, "linear",
            "linear spring–dashpot (LAMMPS `hooke`): F_n = k_n δ - 2ζ sqrt(k_n m*) v_n, k_n = contact.linear_stiffness, ζ from material.restitution";
    }
}

parts! {
    /// Tangential parts (`contact.tangential`).
    Tangential: TangentialPart, TangentialVisitor, key "contact.tangential" {
        Mindlin => Mindlin, "mindlin",
            "Mindlin–Deresiewicz no-slip law with history (paper Eqs 4–7, corrected)";
        HistorySpring => HistorySpring, "history_spring",
            "LIGGGHTS `tangential history`: spring k_t = 8 G* sqrt(R* δ) with dashpot and Coulomb limit (Eq 14)";
        None => NoTangential, "none", "no tangential force (frictionless)";
    }
}

parts! {
    /// Cohesion parts (`contact.cohesion`).
    Cohesion: CohesionPart, CohesionVisitor, key "contact.cohesion" {
        Hamaker => Hamaker, "hamaker",
            "Hamaker van der Waals (paper Eqs 11–12, corrected), h clamped to contact.vdw_h_min, zero beyond contact.vdw_cutoff";
        None => NoCohesion, "none", "no cohesion";
    }
}

parts! {
    /// Rolling parts (`contact.rolling`).
    Rolling: RollingPart, RollingVisitor, key "contact.rolling" {
        ConstantTorque => ConstantTorque, "constant_torque",
            "constant rolling-friction torque μ_r Σ R |F_n| against ω (paper Eq 9, corrected)";
        None => NoRolling, "none", "no rolling friction";
    }
}

/// The parts of one contact law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LawSpec {
    pub normal: Normal,
    pub tangential: Tangential,
    pub cohesion: Cohesion,
    pub rolling: Rolling,
}

/// A named choice of all four parts (`contact.model`).
pub struct Preset {
    pub name: &'static str,
    pub doc: &'static str,
    pub parts: LawSpec,
}

/// The presets; the first is the default.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "present",
        doc: "the paper's present model",
        parts: LawSpec {
            normal: Normal::HertzViscoelastic,
            tangential: Tangential::Mindlin,
            cohesion: Cohesion::Hamaker,
            rolling: Rolling::ConstantTorque,
        },
    },
    Preset {
        name: "hertz_history",
        doc: "LIGGGHTS 3.8 `gran model hertz tangential history`",
        parts: LawSpec {
            normal: Normal::HertzRestitution,
            tangential: Tangential::HistorySpring,
            cohesion: Cohesion::None,
            rolling: Rolling::None,
        },
    },
];

impl LawSpec {
    pub fn preset(name: &str) -> Option<&'static Preset> {
        PRESETS.iter().find(|p| p.name == name)
    }

    pub fn preset_names() -> String {
        PRESETS
            .iter()
            .map(|p| p.name)
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The four part names, "normal+tangential+cohesion+rolling".
    pub fn parts_name(&self) -> String {
        format!(
            "{}+{}+{}+{}",
            self.normal.name(),
            self.tangential.name(),
            self.cohesion.name(),
            self.rolling.name()
        )
    }

    /// History values per contact: the parts' side by side (a rolling part keeps none).
    pub fn history_width(&self) -> usize {
        self.normal.history_width()
            + self.tangential.history_width()
            + self.cohesion.history_width()
    }

    /// Surface gap beyond which the law gives no force: the largest reach of its parts.
    pub fn gap_cutoff(&self, c: &PartContext) -> f64 {
        struct Reach;
        impl LawUser for Reach {
            type Output = f64;
            fn make<L: ContactLaw>(law: L) -> f64 {
                law.gap_cutoff()
            }
        }
        build::<Reach>(self, c)
    }

    /// Each part's check of its coefficients, normal to rolling: the first failure.
    pub fn check(&self, c: &PartContext) -> Result<(), BadCoefficient> {
        self.normal.check(c)?;
        self.tangential.check(c)?;
        self.cohesion.check(c)?;
        self.rolling.check(c)
    }

    /// The `[contact]` keys of the parts' coefficients, each once, normal to rolling.
    pub fn coefficients(&self) -> Vec<&'static str> {
        let mut keys: Vec<&'static str> = Vec::new();
        for k in [
            self.normal.coefficients(),
            self.tangential.coefficients(),
            self.cohesion.coefficients(),
            self.rolling.coefficients(),
        ]
        .concat()
        {
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
        keys
    }

    /// The parts built from `c`, normal to rolling, for their `granpack check` rows.
    fn part_rows(&self, c: &PartContext) -> [Box<dyn PartRows>; 4] {
        [
            self.normal.rows_of(c),
            self.tangential.rows_of(c),
            self.cohesion.rows_of(c),
            self.rolling.rows_of(c),
        ]
    }

    /// The parts' figures of the scene (`granpack check`), normal to rolling.
    pub fn rows(&self, c: &PartContext, bed: &BedFigures) -> Vec<Row> {
        self.part_rows(c).iter().flat_map(|p| p.rows(bed)).collect()
    }

    /// The parts' "matters?" rows (`granpack check`), normal to rolling.
    pub fn matters(&self, c: &PartContext, bed: &BedFigures) -> Vec<Row> {
        self.part_rows(c)
            .iter()
            .flat_map(|p| p.matters(bed))
            .collect()
    }

    /// The cohesion part's figures, built from `c`.
    pub fn cohesion_info(&self, c: &PartContext) -> Box<dyn CohesionInfo> {
        struct Boxed;
        impl CohesionVisitor for Boxed {
            type Output = Box<dyn CohesionInfo>;
            fn visit<P: CohesionPart>(self, part: P) -> Box<dyn CohesionInfo> {
                Box::new(part)
            }
        }
        self.cohesion.with(c, Boxed)
    }

    /// The normal part's figures, built from `c`.
    pub fn normal_info(&self, c: &PartContext) -> Box<dyn NormalInfo> {
        struct Boxed;
        impl NormalVisitor for Boxed {
            type Output = Box<dyn NormalInfo>;
            fn visit<P: NormalPart>(self, part: P) -> Box<dyn NormalInfo> {
                Box::new(part)
            }
        }
        self.normal.with(c, Boxed)
    }
}

/// Build the law of `spec` from `c` and hand it to `U` (a chain of one step per slot, so
/// that the compiler instantiates `U::make` for each combination of part types).
pub fn build<U: LawUser>(spec: &LawSpec, c: &PartContext) -> U::Output {
    spec.normal.with(
        c,
        PickTangential::<U> {
            spec,
            c,
            user: PhantomData,
        },
    )
}

struct PickTangential<'a, U> {
    spec: &'a LawSpec,
    c: &'a PartContext,
    user: PhantomData<U>,
}

impl<U: LawUser> NormalVisitor for PickTangential<'_, U> {
    type Output = U::Output;
    fn visit<N: NormalPart>(self, _: N) -> U::Output {
        let next = PickCohesion::<N, U> {
            spec: self.spec,
            c: self.c,
            parts: PhantomData,
        };
        self.spec.tangential.with(self.c, next)
    }
}

struct PickCohesion<'a, N, U> {
    spec: &'a LawSpec,
    c: &'a PartContext,
    parts: PhantomData<(N, U)>,
}

impl<N: NormalPart, U: LawUser> TangentialVisitor for PickCohesion<'_, N, U> {
    type Output = U::Output;
    fn visit<T: TangentialPart>(self, _: T) -> U::Output {
        let next = PickRolling::<N, T, U> {
            spec: self.spec,
            c: self.c,
            parts: PhantomData,
        };
        self.spec.cohesion.with(self.c, next)
    }
}

struct PickRolling<'a, N, T, U> {
    spec: &'a LawSpec,
    c: &'a PartContext,
    parts: PhantomData<(N, T, U)>,
}

impl<N: NormalPart, T: TangentialPart, U: LawUser> CohesionVisitor for PickRolling<'_, N, T, U> {
    type Output = U::Output;
    fn visit<C: CohesionPart>(self, _: C) -> U::Output {
        let next = Assemble::<N, T, C, U> {
            c: self.c,
            parts: PhantomData,
        };
        self.spec.rolling.with(self.c, next)
    }
}

struct Assemble<'a, N, T, C, U> {
    c: &'a PartContext,
    parts: PhantomData<(N, T, C, U)>,
}

impl<N: NormalPart, T: TangentialPart, C: CohesionPart, U: LawUser> RollingVisitor
    for Assemble<'_, N, T, C, U>
{
    type Output = U::Output;
    fn visit<R: RollingPart>(self, _: R) -> U::Output {
        U::make(Law::<N, T, C, R>::new(self.c))
    }
}

/// The parts and presets as a Markdown list (docs/config.md holds exactly this text).
pub fn markdown() -> String {
    fn slot(out: &mut String, key: &str, rows: impl Iterator<Item = (&'static str, &'static str)>) {
        out.push_str(&format!("`{key}`:\n"));
        for (name, doc) in rows {
            out.push_str(&format!("- `{name}`: {doc}\n"));
        }
        out.push('\n');
    }
    let mut s = String::new();
    slot(
        &mut s,
        "contact.model",
        PRESETS.iter().map(|p| (p.name, p.doc)),
    );
    slot(
        &mut s,
        Normal::KEY,
        Normal::ALL.iter().map(|p| (p.name(), p.doc())),
    );
    slot(
        &mut s,
        Tangential::KEY,
        Tangential::ALL.iter().map(|p| (p.name(), p.doc())),
    );
    slot(
        &mut s,
        Cohesion::KEY,
        Cohesion::ALL.iter().map(|p| (p.name(), p.doc())),
    );
    slot(
        &mut s,
        Rolling::KEY,
        Rolling::ALL.iter().map(|p| (p.name(), p.doc())),
    );
    s.push_str("Presets:\n");
    for p in PRESETS {
        s.push_str(&format!("- `{}` = {}\n", p.name, p.parts.parts_name()));
    }
    s
}
