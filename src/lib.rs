//! granpack: discrete element method for the packing of microsized spheres.
//!
//! Layers (docs/architecture.md): `physics` holds the contact laws, composed of parts,
//! as pure functions; `config` reads and validates scenes; `state` owns the particle
//! store, its column table and the snapshots files hold; `parallel` owns MPI; `io` writes
//! and reads HDF5 and JSON; `engine` owns the neighbor lists and the step loop;
//! `analysis` measures the settled bed; `runner`, `cli` and `collide` are the commands.

pub mod analysis;
pub mod cli;
pub mod collide;
pub mod config;
pub mod engine;
pub mod error;
pub mod io;
pub mod parallel;
pub mod physics;
pub mod runner;
pub mod state;
