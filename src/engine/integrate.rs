//! Velocity Verlet for translation and rotation (as LAMMPS/LIGGGHTS `nve/sphere`).
//!
//! Step: half kick (v, ω), drift (x), forces at x(t+dt) with the half-step velocities,
//! half kick. Velocity-dependent forces therefore see v(t+dt/2), as in LIGGGHTS, and a
//! force is applied over one full dt split across two half kicks.

use crate::state::Store;

/// First half kick and drift of the owned particles.
pub fn first_half(s: &mut Store, dt: f64) {
    let h = 0.5 * dt;
    for k in 0..s.n_owned {
        s.v[k] += (h * s.inv_mass[k]) * s.force[k];
        s.x[k] += dt * s.v[k];
        s.omega[k] += (h * s.inv_inertia[k]) * s.torque[k];
    }
}

/// Second half kick; returns the largest squared speed of the owned particles and how
/// many of them are faster than `v_slow`.
pub fn second_half(s: &mut Store, dt: f64, v_slow: f64) -> (f64, u64) {
    let h = 0.5 * dt;
    let slow2 = v_slow * v_slow;
    let mut vmax2 = 0.0f64;
    let mut moving = 0u64;
    for k in 0..s.n_owned {
        s.v[k] += (h * s.inv_mass[k]) * s.force[k];
        s.omega[k] += (h * s.inv_inertia[k]) * s.torque[k];
        let v2 = s.v[k].norm_squared();
        vmax2 = vmax2.max(v2);
        moving += (v2 > slow2) as u64;
    }
    (vmax2, moving)
}
