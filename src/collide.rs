//! `granpack collide`: one two-body impact with a scene's material, contact model and time
//! step, measured the way a contact law is calibrated (rebound ratios, contact time, peak
//! overlap, spin).
//!
//! The impact runs through the same engine as a packing (store, neighbor list, force loop,
//! integrator), with gravity off. The normal is z: a sphere falls on the floor (`wall`), or
//! two spheres meet head-on or obliquely in the middle of the box. The impact velocity
//! `v` makes the angle `angle` with the normal; `spin` is sphere 1's initial angular
//! velocity about y, the axis normal to the plane of impact. Contact start and end are
//! interpolated within the step (linear in the gap) and the peak overlap by a parabola
//! through the largest sample, so that the measures converge with dt as the trajectory
//! does, not at the resolution of one step.

use crate::config::Scene;
use crate::engine::{Simulation, Store};
use crate::error::{num, Error, Result};
use crate::parallel::Comm;
use crate::physics::Vec3;
use serde::Serialize;
use std::io::Write;

/// What to collide.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactSpec {
    /// Impact speed (m/s): relative speed of the two centres, or the sphere's speed.
    pub speed: f64,
    /// Angle of the impact velocity from the normal (degrees, 0 = head-on).
    pub angle_deg: f64,
    /// Initial angular velocity of sphere 1 about y (rad/s).
    pub spin: f64,
    /// Sphere against the floor instead of two spheres.
    pub wall: bool,
    /// Sphere diameter (m).
    pub diameter: f64,
    /// Give up after this many steps (the spheres may stay in contact).
    pub max_steps: u64,
}

/// How an impact ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The surfaces parted beyond every force's range.
    Separated,
    /// The rebound did not carry the spheres out of range (they came back), or the
    /// normal motion came to rest in contact: a sticking impact. The probe stops there,
    /// before a captured sphere rolls anywhere else.
    Captured,
    /// Still in contact after `max_steps`.
    InContactAtMaxSteps,
}

/// What one impact measured. Velocities are of sphere 1 relative to sphere 2 (or the
/// wall), split along the normal of the impact (z) and along x, the tangential
/// direction of the impact, when the probe ended.
#[derive(Debug, Clone, Serialize)]
pub struct ImpactResult {
    pub model: String,
    pub dt_s: f64,
    pub dt_over_rayleigh: f64,
    pub speed_m_s: f64,
    pub angle_deg: f64,
    pub wall: bool,
    pub diameter_m: f64,
    /// The surfaces parted again (false: captured, or in contact at `max_steps`).
    pub separated: bool,
    pub outcome: Outcome,
    /// -v_n(after) / v_n(before) of the centres (about 0 for a captured impact).
    pub normal_restitution: f64,
    /// v_t(after) / v_t(before) of the centres (NaN for a head-on impact).
    pub tangential_ratio: f64,
    /// v_t of the centres after the impact (m/s): what a head-on impact with spin
    /// measures, where the ratio is undefined.
    pub tangential_velocity_after_m_s: f64,
    /// Tangential velocity of the contact point after / before (NaN when it was zero).
    pub contact_point_tangential_ratio: f64,
    /// Angle of the rebound velocity from the normal (degrees).
    pub rebound_angle_deg: f64,
    /// Sphere 1's angular velocity about y after the impact (rad/s).
    pub spin_after: f64,
    /// From first touch to separation, interpolated within the step, or to the end of
    /// the probe when the spheres did not separate (s).
    pub contact_time_s: f64,
    pub contact_steps: u64,
    pub max_overlap_m: f64,
    /// Largest normal contact force (N, from the force on sphere 1 along n).
    pub max_normal_force_n: f64,
    /// Largest tangential force (N).
    pub max_tangential_force_n: f64,
    /// Kinetic energy (translation + rotation) after / before.
    pub kinetic_energy_ratio: f64,
    pub steps: u64,
}

/// One step of the impact, for `--trace`.
struct Sample {
    step: u64,
    gap: f64,
    f_n: f64,
    f_t: f64,
    v_n: f64,
    v_t: f64,
    spin: f64,
}

/// The measures of the state a probe ends in: the relative velocity of the centres, the
/// tangential velocity of the contact point, sphere 1's spin and the kinetic energy.
struct End {
    v_rel: Vec3,
    contact_point_t: f64,
    spin: f64,
    kinetic_energy: f64,
    step: u64,
}

/// The scene of the impact: the scene's physics without gravity, walls only for `wall`.
fn impact_scene(scene: &Scene, spec: &ImpactSpec) -> Scene {
    let mut s = scene.clone();
    s.run.gravity = Vec3::zeros();
    s.law.walls = spec.wall;
    s.run.stop_at_equilibrium = false;
    s.run.trace_ids.clear();
    s.particles.max_diameter = s.particles.max_diameter.max(spec.diameter);
    s.particles.min_diameter = s.particles.min_diameter.min(spec.diameter);
    s
}

/// Surface gap at the start: outside every force's range, so that the impact speed is
/// the speed at the edge of the interaction (vdW accelerates the approach from there).
fn start_gap(sc: &Scene) -> f64 {
    sc.gap_cutoff() + 0.2e-6
}

impl ImpactSpec {
    /// Check the impact against `scene` before it runs (exit 2 on a bad one): the
    /// options' ranges, the scene's time step for this sphere, and enough steps for the
    /// surfaces to meet.
    pub fn validate(&self, scene: &Scene) -> Result<()> {
        let bad = |m: String| Err(Error::input(m));
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return bad(format!("--speed: must be > 0 m/s, got {}", num(self.speed)));
        }
        if !(self.angle_deg.is_finite() && (0.0..90.0).contains(&self.angle_deg)) {
            return bad(format!(
                "--angle: must be in [0, 90) degrees from the normal, got {}",
                num(self.angle_deg)
            ));
        }
        if !self.spin.is_finite() {
            return bad("--spin: must be finite".into());
        }
        let d_max = scene.box_size.min() / 4.0;
        if !(self.diameter > 0.0 && self.diameter < d_max) {
            return bad(format!(
                "--diameter: must be in (0, {d_max:.3e}) m (a quarter of the box), got {}",
                num(self.diameter)
            ));
        }
        let sc = impact_scene(scene, self);
        let r = 0.5 * self.diameter;
        if let Some(why) = sc
            .law
            .normal_info()
            .time_step_error(sc.dt(), r, sc.material().mass(r))
        {
            return bad(format!("--diameter {}: run.dt {why}", num(self.diameter)));
        }
        // Along x the sphere (wall) or each sphere of the pair (from its offset start)
        // travels gap0·tanθ, or half of it, from the middle of the box to the touch.
        let travel = start_gap(&sc) * self.angle_deg.to_radians().tan();
        let reach = if self.wall { travel } else { 0.5 * travel };
        if reach + r + sc.gap_cutoff() >= 0.5 * sc.box_size.x {
            return bad(format!(
                "--angle {}: the spheres would travel {reach:.3e} m along x from the middle of the box before they touch, more than the box ({:.3e} m wide) leaves them; use a smaller angle or a wider box.size",
                num(self.angle_deg),
                sc.box_size.x
            ));
        }
        let approach = self.steps_to_touch(&sc);
        if (self.max_steps as f64) <= approach {
            return bad(format!(
                "--max-steps {}: the surfaces start {:.3e} m apart and meet only after about {} steps at {:.3e} m/s along the normal; allowed: more than that (default 200000)",
                self.max_steps,
                start_gap(&sc),
                if approach < 1e15 {
                    format!("{:.0}", approach.ceil())
                } else {
                    format!("{approach:.3e}")
                },
                self.speed * self.angle_deg.to_radians().cos()
            ));
        }
        Ok(())
    }

    /// Steps until the surfaces meet on a straight approach (attraction only shortens it).
    fn steps_to_touch(&self, sc: &Scene) -> f64 {
        start_gap(sc) / (self.speed * self.angle_deg.to_radians().cos()) / sc.dt()
    }
}

/// Relative state of sphere 1 against sphere 2 (or the wall): gap, normal, and the
/// relative centre velocity.
fn relative(store: &Store, wall: bool) -> (f64, Vec3, Vec3) {
    if wall {
        (store.x[0].z - store.radius[0], Vec3::z(), store.v[0])
    } else {
        let d = store.x[0] - store.x[1];
        let dist = d.norm();
        (
            dist - store.radius[0] - store.radius[1],
            d / dist,
            store.v[0] - store.v[1],
        )
    }
}

fn kinetic_energy(store: &Store) -> f64 {
    store.kinetic_energy()
}

/// The two spheres (or the sphere over the floor) at the start, moving at the impact
/// velocity. A pair starts offset along x so that, flying straight, its line of centres
/// is along z when the surfaces meet: the impact has the angle asked for, at any angle
/// (started one above the other, a grazing pair would pass without touching).
fn start(sc: &Scene, spec: &ImpactSpec, r: f64, mass: f64) -> Store {
    let gap0 = start_gap(sc);
    let theta = spec.angle_deg.to_radians();
    let b = sc.box_size;
    let c = Vec3::new(0.5 * b.x, 0.5 * b.y, 0.5 * b.z);
    let v = spec.speed;
    let mut store = Store::default();
    if spec.wall {
        let dir = Vec3::new(theta.sin(), 0.0, -theta.cos());
        store.push_owned(0, r, mass, Vec3::new(c.x, c.y, r + gap0));
        store.v[0] = v * dir;
    } else {
        // Sphere 1 below, moving up: it approaches sphere 2 along -n (n from 2 to 1, -z).
        let shift = Vec3::new(0.5 * gap0 * theta.tan(), 0.0, 0.0);
        store.push_owned(
            0,
            r,
            mass,
            c + Vec3::new(0.0, 0.0, -(r + 0.5 * gap0)) - shift,
        );
        store.push_owned(1, r, mass, c + Vec3::new(0.0, 0.0, r + 0.5 * gap0) + shift);
        let half = 0.5 * v * Vec3::new(theta.sin(), 0.0, theta.cos());
        store.v[0] = half;
        store.v[1] = -half;
    }
    store.omega[0] = Vec3::new(0.0, spec.spin, 0.0);
    store
}

/// A normal speed below this fraction of the approach speed is rest (1e-6: too slow to
/// escape any cohesion from contact at the speeds a probe is asked for).
const REST_FRACTION: f64 = 1e-6;
/// Shortest rest (in steps) that ends a probe.
const MIN_REST_STEPS: usize = 10;

/// Watches the samples of an impact, one by one, for its first touch and for a capture:
/// after the touch, the normal velocity turned outward (beyond rest) and came back, or it
/// has been at rest for as long as the impact took to reach rest (and 10 steps at
/// least). At the turning point of a rebound the normal velocity only passes through
/// zero, for a small fraction of the contact. A capture is looked for only with a law
/// that attracts (cohesion): without one nothing holds spheres in contact or pulls them
/// back (gravity is off), and an overdamped contact that creeps apart must be followed to
/// its end.
struct Watch {
    cohesive: bool,
    /// |v_n| at or below this is rest.
    rest: f64,
    touch: Option<usize>,
    rebounding: bool,
    /// Samples since the touch at which the current rest began.
    rest_since: Option<usize>,
    captured_at: Option<usize>,
}

impl Watch {
    fn new(cohesive: bool, approach: f64) -> Watch {
        Watch {
            cohesive,
            rest: REST_FRACTION * approach.abs(),
            touch: None,
            rebounding: false,
            rest_since: None,
            captured_at: None,
        }
    }

    /// Sample `k` of the impact.
    fn observe(&mut self, k: usize, s: &Sample) {
        if self.captured_at.is_some() {
            return;
        }
        let touch = match self.touch {
            Some(t) => t,
            None if s.gap < 0.0 => *self.touch.insert(k),
            None => return,
        };
        if !self.cohesive {
            return;
        }
        let i = k - touch;
        if s.v_n > self.rest {
            self.rebounding = true;
        } else if self.rebounding && s.v_n <= 0.0 {
            self.captured_at = Some(k);
            return;
        }
        if s.v_n.abs() <= self.rest {
            let since = *self.rest_since.get_or_insert(i);
            if i + 1 - since >= MIN_REST_STEPS.max(since) {
                self.captured_at = Some(k);
            }
        } else {
            self.rest_since = None;
        }
    }
}

/// Tangential velocity (along x) of the contact point of sphere 1 against sphere 2 (or
/// the wall) in the frame of normal `n`, for the relative centre velocity `v_rel`.
fn contact_point_t(s: &Store, wall: bool, n: Vec3, v_rel: Vec3) -> f64 {
    let w = if wall {
        s.radius[0] * s.omega[0]
    } else {
        s.radius[0] * s.omega[0] + s.radius[1] * s.omega[1]
    };
    (v_rel - w.cross(&n)).x
}

impl End {
    /// The measures of `s` at `step`, in the frame of the impact's normal `n0`.
    fn of(s: &Store, wall: bool, n0: Vec3, step: u64) -> End {
        let (_, _, v_rel) = relative(s, wall);
        End {
            v_rel,
            contact_point_t: contact_point_t(s, wall, n0, v_rel),
            spin: s.omega[0].y,
            kinetic_energy: kinetic_energy(s),
            step,
        }
    }
}

/// An impact stepped to its end: every step's sample, how it ended, the end state.
struct Probe {
    samples: Vec<Sample>,
    outcome: Outcome,
    end: End,
}

/// Step `sim` until the surfaces part beyond `clear` (and 10 steps more, in chunks of
/// 100), the impact is captured (with cohesion: `clear` > 0), or `spec.max_steps`.
fn step_impact(mut sim: Simulation, spec: &ImpactSpec, n0: Vec3, vn0: f64) -> Result<Probe> {
    // After separation, fly on until every force is out of range (the vdW cutoff; contact
    // forces end at touch) and a few more steps.
    let clear = sim.scene.gap_cutoff();
    let comm = Comm::serial();
    let mut samples: Vec<Sample> = Vec::new();
    let mut done_at: Option<u64> = None;
    let mut outcome = Outcome::InContactAtMaxSteps;
    let mut watch = Watch::new(clear > 0.0, vn0);
    // The state at a capture, taken at its step (the chunk runs on past it).
    let mut at_capture: Option<End> = None;
    while sim.step < spec.max_steps && done_at.is_none_or(|d| sim.step < d + 10) {
        let chunk = 100.min(spec.max_steps - sim.step);
        sim.run(&comm, chunk, |s| {
            if watch.captured_at.is_some() {
                return; // the probe ended at the capture
            }
            let (gap, n, v_rel) = relative(&s.store, spec.wall);
            let f = s.store.force[0];
            let f_n = f.dot(&n);
            let sample = Sample {
                step: s.step,
                gap,
                f_n,
                f_t: (f - f_n * n).norm(),
                v_n: v_rel.dot(&n),
                v_t: v_rel.x,
                spin: s.store.omega[0].y,
            };
            watch.observe(samples.len(), &sample);
            samples.push(sample);
            if watch.captured_at.is_some() {
                at_capture = Some(End::of(&s.store, spec.wall, n0, s.step));
            }
        })?;
        if at_capture.is_some() {
            outcome = Outcome::Captured;
            break;
        }
        if done_at.is_none()
            && watch.touch.is_some()
            && samples.last().is_some_and(|s| s.gap > clear)
        {
            done_at = Some(sim.step);
            outcome = Outcome::Separated;
        }
    }
    if watch.touch.is_none() {
        return Err(Error::run(format!(
            "collide: the surfaces did not meet within --max-steps {} (they started {:.3e} m apart)",
            spec.max_steps,
            start_gap(&sim.scene)
        )));
    }
    let end = at_capture.unwrap_or_else(|| End::of(&sim.store, spec.wall, n0, sim.step));
    Ok(Probe {
        samples,
        outcome,
        end,
    })
}

/// One CSV line per step (`--trace`).
fn write_trace(out: &mut dyn Write, samples: &[Sample], dt: f64) -> Result<()> {
    let io = |e: std::io::Error| Error::run(format!("collide trace: {e}"));
    writeln!(
        out,
        "step,time_s,gap_m,normal_force_n,tangential_force_n,v_n_m_s,v_t_m_s,spin_rad_s"
    )
    .map_err(io)?;
    for s in samples {
        writeln!(
            out,
            "{},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            s.step,
            s.step as f64 * dt,
            s.gap,
            s.f_n,
            s.f_t,
            s.v_n,
            s.v_t,
            s.spin
        )
        .map_err(io)?;
    }
    out.flush().map_err(io)
}

/// Contact time (s) and steps, interpolated linearly in the gap between the steps around
/// its ends (to the last sample when the surfaces did not part, `separated` false), and
/// the peak overlap, from the start gap `gap0` and the samples.
fn contact_interval(gap0: f64, samples: &[Sample], separated: bool, dt: f64) -> (f64, u64, f64) {
    let gaps: Vec<f64> = std::iter::once(gap0)
        .chain(samples.iter().map(|s| s.gap))
        .collect();
    let first = gaps.iter().position(|&g| g < 0.0);
    let last = first.and_then(|f| gaps[f..].iter().position(|&g| g >= 0.0).map(|k| f + k));
    let cross = |k: usize| -> f64 {
        // Time (in steps) where the gap passes zero between sample k-1 and k.
        let (a, b) = (gaps[k - 1], gaps[k]);
        (k - 1) as f64 + a / (a - b)
    };
    let (time, steps) = match (first, last) {
        (Some(f), Some(l)) if separated => ((cross(l) - cross(f)) * dt, (l - f) as u64),
        (Some(f), _) => ((gaps.len() - f) as f64 * dt, (gaps.len() - f) as u64),
        _ => (0.0, 0),
    };
    let max_overlap = peak(&gaps.iter().map(|g| -g).collect::<Vec<f64>>()).max(0.0);
    (time, steps, max_overlap)
}

/// Run one impact. `trace`, if given, receives one CSV line per step. The spec must be
/// valid for the scene ([`ImpactSpec::validate`]).
pub fn collide(
    scene: &Scene,
    spec: &ImpactSpec,
    trace: Option<&mut dyn Write>,
) -> Result<ImpactResult> {
    let sc = impact_scene(scene, spec);
    let r = 0.5 * spec.diameter;
    let gap0 = start_gap(&sc);
    let store = start(&sc, spec, r, sc.material().mass(r));
    // The normal of the impact is z (a pair meets with its line of centres along z).
    let n0 = if spec.wall { Vec3::z() } else { -Vec3::z() };
    let before = End::of(&store, spec.wall, n0, 0);
    let vn0 = before.v_rel.dot(&n0);
    let vt0 = before.v_rel.x;
    let (dt, t_r) = (sc.dt(), sc.material().rayleigh_time(r));
    let probe = step_impact(Simulation::from_store(sc, store), spec, n0, vn0)?;
    if let Some(out) = trace {
        write_trace(out, &probe.samples, dt)?;
    }
    let separated = probe.outcome == Outcome::Separated;
    let (contact_time, contact_steps, max_overlap) =
        contact_interval(gap0, &probe.samples, separated, dt);
    // After the impact in the frame of the impact (the normal of first touch): the line of
    // centres has turned as the spheres slid past each other. A captured impact ends at
    // its capture.
    let end = &probe.end;
    let vn1 = end.v_rel.dot(&n0);
    let vt1 = end.v_rel.x;
    let nan_if_zero = |a: f64, b: f64| if b != 0.0 { a / b } else { f64::NAN };
    let samples = &probe.samples;
    Ok(ImpactResult {
        model: scene.law.model_name.clone(),
        dt_s: dt,
        dt_over_rayleigh: dt / t_r,
        speed_m_s: spec.speed,
        angle_deg: spec.angle_deg,
        wall: spec.wall,
        diameter_m: spec.diameter,
        separated,
        outcome: probe.outcome,
        normal_restitution: -vn1 / vn0,
        tangential_ratio: nan_if_zero(vt1, vt0),
        tangential_velocity_after_m_s: vt1,
        contact_point_tangential_ratio: nan_if_zero(end.contact_point_t, before.contact_point_t),
        rebound_angle_deg: vt1.atan2(vn1).to_degrees(),
        spin_after: end.spin,
        contact_time_s: contact_time,
        contact_steps,
        max_overlap_m: max_overlap,
        max_normal_force_n: samples.iter().map(|s| s.f_n).fold(0.0, f64::max),
        max_tangential_force_n: samples.iter().map(|s| s.f_t).fold(0.0, f64::max),
        kinetic_energy_ratio: end.kinetic_energy / before.kinetic_energy,
        steps: end.step,
    })
}

/// Peak of a sampled smooth curve: the vertex of the parabola through the largest sample
/// and its neighbours (the sample itself at the ends).
fn peak(y: &[f64]) -> f64 {
    let Some((k, &m)) = y.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return 0.0;
    };
    if k == 0 || k + 1 >= y.len() {
        return m;
    }
    let (a, b, c) = (y[k - 1], m, y[k + 1]);
    let curv = a - 2.0 * b + c;
    if curv >= 0.0 {
        return m;
    }
    b - 0.125 * (c - a) * (c - a) / curv
}

#[cfg(test)]
mod tests {
    use super::peak;

    #[test]
    fn parabola_vertex_is_exact_for_a_parabola() {
        // y = 3 - (x - 2.3)^2 sampled at integers: vertex 3 at 2.3.
        let y: Vec<f64> = (0..6).map(|x| 3.0 - (x as f64 - 2.3).powi(2)).collect();
        assert!((peak(&y) - 3.0).abs() < 1e-12);
        assert_eq!(peak(&[1.0, 2.0]), 2.0);
        assert_eq!(peak(&[]), 0.0);
    }
}
