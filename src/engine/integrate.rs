//! Velocity Verlet for translation and rotation (as LAMMPS/LIGGGHTS `nve/sphere`).
//!
//! Step: half kick (v, ω), drift (x), forces at x(t+dt) with the half-step velocities,
//! half kick. Velocity-dependent forces therefore see v(t+dt/2), as in LIGGGHTS, and a
//! force is applied over one full dt split across two half kicks.

use crate::state::Store;

/// First half kick and drift of the owned particles.
pub fn first_half(s: &mut Store, dt: f64) {
    let h = 0.5 * dt;
    let n = s.n_owned;
    let rows = s.v[..n]
        .iter_mut()
        .zip(&mut s.x[..n])
        .zip(&mut s.omega[..n])
        .zip(&s.force[..n])
        .zip(&s.torque[..n])
        .zip(s.inv_mass[..n].iter().zip(&s.inv_inertia[..n]));
    // The new velocity is kept in a register for the drift: reading it back from the
    // store (what the indexed form compiled to) stalls on store forwarding.
    for (((((v, x), omega), f), t), (inv_m, inv_i)) in rows {
        let v_new = *v + (h * inv_m) * f;
        *v = v_new;
        *x += dt * v_new;
        *omega += (h * inv_i) * t;
    }
}

/// The largest squared speed of the owned particles and how many are faster than
/// `v_slow`: what [`second_half`] returned for the state as it left it.
pub fn speeds(s: &Store, v_slow: f64) -> (f64, u64) {
    let slow2 = v_slow * v_slow;
    s.v[..s.n_owned]
        .iter()
        .fold((0.0f64, 0u64), |(vmax2, moving), v| {
            let v2 = v.norm_squared();
            (vmax2.max(v2), moving + (v2 > slow2) as u64)
        })
}

/// Second half kick; returns the largest squared speed of the owned particles and how
/// many of them are faster than `v_slow`.
pub fn second_half(s: &mut Store, dt: f64, v_slow: f64) -> (f64, u64) {
    let h = 0.5 * dt;
    let slow2 = v_slow * v_slow;
    let mut vmax2 = 0.0f64;
    let mut moving = 0u64;
    let n = s.n_owned;
    let rows = s.v[..n]
        .iter_mut()
        .zip(&mut s.omega[..n])
        .zip(&s.force[..n])
        .zip(&s.torque[..n])
        .zip(s.inv_mass[..n].iter().zip(&s.inv_inertia[..n]));
    for ((((v, omega), f), t), (inv_m, inv_i)) in rows {
        // The speed from the register, not re-read from the store (see first_half).
        let v_new = *v + (h * inv_m) * f;
        *v = v_new;
        *omega += (h * inv_i) * t;
        let v2 = v_new.norm_squared();
        vmax2 = vmax2.max(v2);
        moving += (v2 > slow2) as u64;
    }
    (vmax2, moving)
}
