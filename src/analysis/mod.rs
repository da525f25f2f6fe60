// TEMPORARY compile shim, replaced by the analysis helper's module.
use crate::physics::Vec3;
use serde::Serialize;
pub struct BedInput<'a> {
    pub positions: &'a [Vec3],
    pub radii: &'a [f64],
    pub box_size: Vec3,
    pub mean_diameter: f64,
    pub vdw_force: &'a [Vec3],
    pub contact_force: &'a [Vec3],
}
pub struct AnalysisParams {
    pub contact_factor: f64,
    pub core_margin: f64,
    pub rdf_bin: f64,
    pub rdf_max: f64,
    pub force_bins: usize,
    pub unit_length: f64,
    pub unit_force: f64,
}
#[derive(Serialize, Clone, Debug, Default)]
pub struct Histogram {
    pub bins: Vec<f64>,
    pub counts: Vec<u64>,
    pub mean: f64,
    pub std: f64,
}
#[derive(Serialize, Clone, Debug, Default)]
pub struct ForceStats {
    pub vdw: Histogram,
    pub contact: Histogram,
    pub resultant: Histogram,
}
#[derive(Serialize, Clone, Debug, Default)]
pub struct Rdf {
    pub r: Vec<f64>,
    pub g: Vec<f64>,
}
#[derive(Serialize, Clone, Debug, Default)]
pub struct Window {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}
#[derive(Serialize, Clone, Debug, Default)]
pub struct BedStats {
    pub bed_height: f64,
    pub porosity_bed: f64,
    pub porosity_core: f64,
    pub core_window: Window,
    pub coordination_number: f64,
    pub coordination_number_core: f64,
    pub core_particles: usize,
    pub rdf: Rdf,
    pub forces: ForceStats,
}
pub fn analyse(_i: &BedInput, _p: &AnalysisParams) -> BedStats {
    BedStats::default()
}
