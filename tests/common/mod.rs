//! Shared helpers for the integration tests: scenes from the default config with
//! overrides, and small hand-built particle sets.
#![allow(dead_code)]

use granpack::config::{self, Scene};
use granpack::engine::{Simulation, Store};
use granpack::parallel::Comm;
use granpack::physics::Vec3;

pub fn default_text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml"))
        .expect("configs/default.toml")
}

/// The default scene with `sets` applied (as `--set` would).
pub fn scene(sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let loaded =
        config::from_text(&default_text(), "default.toml", &sets).expect("valid overrides");
    Scene::new(&loaded).expect("valid scene")
}

/// A particle to put into a hand-built store.
#[derive(Clone, Copy, Debug)]
pub struct P {
    pub r: f64,
    pub x: Vec3,
    pub v: Vec3,
    pub w: Vec3,
}

pub fn p(r: f64, x: [f64; 3], v: [f64; 3]) -> P {
    P {
        r,
        x: Vec3::from(x),
        v: Vec3::from(v),
        w: Vec3::zeros(),
    }
}

pub fn sim_with(scene: Scene, parts: &[P]) -> Simulation {
    let mut store = Store::default();
    for (i, q) in parts.iter().enumerate() {
        store.push_owned(i as u64, q.r, scene.material.mass(q.r), q.x);
        store.v[i] = q.v;
        store.omega[i] = q.w;
    }
    Simulation::from_store(scene, store)
}

/// Run `n` steps, calling `f` after each.
pub fn steps(sim: &mut Simulation, n: u64, f: impl FnMut(&Simulation)) {
    sim.run(&Comm::serial(), n, f).expect("run succeeds");
}

/// Scene settings for an isolated two-body test: no walls, no gravity, never stop early.
pub const ISOLATED: [&str; 3] = [
    "contact.walls=false",
    "run.gravity=[0.0, 0.0, 0.0]",
    "run.stop_at_equilibrium=false",
];

pub fn with(base: &[&str], more: &[&str]) -> Vec<String> {
    base.iter().chain(more).map(|s| s.to_string()).collect()
}

pub fn scene_s(sets: &[String]) -> Scene {
    let v: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
    scene(&v)
}
