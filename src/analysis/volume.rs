//! Volume of a sphere inside an axis-aligned box (the porosity windows).
//!
//! Cases, cheapest first:
//! - sphere fully outside: 0; fully inside: `4/3 π R³`;
//! - box faces of one axis only cut the sphere (one plane: a cap; two: a slab): closed
//!   form `π ∫ (R² - t²) dt`;
//! - faces of two or three axes cut it: a 1-D Gauss–Legendre quadrature of the *exact*
//!   area of the disk cross-section inside the x–y rectangle ([`disk_rect_area`], closed
//!   form) along z. The z range is split at every z where the disk edge crosses a
//!   rectangle edge line or corner (the kinks of the area), each piece is integrated in
//!   θ (z = R sin θ, so the disk radius R cos θ is analytic) after the map
//!   `θ = p + (q - p)(3u² - 2u³)`, whose derivative vanishes at both ends and absorbs the
//!   `(θ - θ₀)^{3/2}` onsets at the kinks, with 4 panels × 16 points per piece. Measured
//!   worst relative error 2.6e-11 over a random battery of cuts (tests), far under the
//!   1e-4 the porosity needs; only spheres on window edges take this path, so its cost
//!   (~1000 area evaluations per sphere) does not matter.

use super::Window;
use crate::physics::Vec3;
use std::f64::consts::PI;
use std::sync::OnceLock;

/// Gauss–Legendre points per panel of the quadrature.
const GL_POINTS: usize = 16;
/// Panels per piece between two kinks of the cross-section area.
const PANELS: usize = 4;

/// Volume of the sphere (`center`, `radius`) that lies inside `window`.
///
/// Exact in closed form when at most one axis of the window cuts the sphere, otherwise a
/// quadrature accurate to ~1e-10 relative. Non-finite input or a non-positive radius
/// gives 0 (such a particle has no volume to count).
pub fn sphere_box_volume(center: Vec3, radius: f64, window: &Window) -> f64 {
    if !(radius > 0.0 && radius.is_finite() && center.iter().all(|c| c.is_finite())) {
        return 0.0;
    }
    // Window limits relative to the centre, clipped to the sphere's extent [-R, R].
    let mut a = [0.0; 3];
    let mut b = [0.0; 3];
    let mut cut = [false; 3];
    for k in 0..3 {
        let lo = window.lo[k] - center[k];
        let hi = window.hi[k] - center[k];
        if hi <= -radius || lo >= radius || lo >= hi {
            return 0.0;
        }
        a[k] = lo.max(-radius);
        b[k] = hi.min(radius);
        cut[k] = lo > -radius || hi < radius;
    }
    let full = 4.0 / 3.0 * PI * radius.powi(3);
    match cut.iter().filter(|&&c| c).count() {
        0 => full,
        1 => {
            // Only one axis cuts: cap (one face) or slab (two faces), closed form.
            let k = cut.iter().position(|&c| c).unwrap_or(0);
            slab_volume(radius, a[k], b[k])
        }
        _ => quadrature_volume(radius, a, b).clamp(0.0, full),
    }
}

/// `π ∫_a^b (R² - t²) dt`: the part of a sphere (centre at 0) between two parallel planes
/// at `a < b` (both within [-R, R]). With `a = -R` it is the cap formula
/// `π h² (3R - h) / 3`, `h = b + R`.
pub fn slab_volume(radius: f64, a: f64, b: f64) -> f64 {
    // Factored as π (b - a)/3 · [(R² - a²) + (R² - b²) + (R² - ab)]: every term is
    // non-negative for |a|, |b| <= R, so thin caps and slabs keep full relative precision
    // (the primitive R² t - t³/3 at both ends would cancel).
    let (ra, rb) = ((radius - a) * (radius + a), (radius - b) * (radius + b));
    PI * (b - a) / 3.0 * (ra + rb + (radius * radius - a * b))
}

/// The quadrature path of [`sphere_box_volume`] for a sphere at the origin and clipped
/// relative limits `a[k] <= b[k]` within [-R, R]. Public in the crate so the tests can
/// compare it against the closed forms on cases the fast paths would otherwise take.
pub(crate) fn quadrature_volume(radius: f64, a: [f64; 3], b: [f64; 3]) -> f64 {
    let r2 = radius * radius;
    // Kinks of the cross-section area A(z): where the disk radius ρ(z) = sqrt(R² - z²)
    // equals the distance from the axis to a rectangle edge line or corner.
    let mut dists = [0.0; 8];
    dists[..4].copy_from_slice(&[a[0].abs(), b[0].abs(), a[1].abs(), b[1].abs()]);
    let mut n = 4;
    for &x in &[a[0], b[0]] {
        for &y in &[a[1], b[1]] {
            dists[n] = x.hypot(y);
            n += 1;
        }
    }
    let mut breaks: Vec<f64> = Vec::with_capacity(18);
    breaks.push(a[2]);
    breaks.push(b[2]);
    for &d in &dists {
        if d < radius {
            let t = (r2 - d * d).sqrt();
            for z in [-t, t] {
                if z > a[2] && z < b[2] {
                    breaks.push(z);
                }
            }
        }
    }
    breaks.sort_by(f64::total_cmp);
    breaks.dedup();

    // Integrate in θ, z = R sin θ: the cross-section radius ρ = R cos θ is analytic in θ,
    // while in z it has branch points at z = ±R just beyond the outer pieces. Each piece
    // is mapped by the smoothstep and split into PANELS equal panels in u (the remaining
    // complex singularities near the piece ends make one panel converge only to ~1e-7).
    let (nodes, weights) = gauss_legendre();
    let mut total = 0.0;
    for w in breaks.windows(2) {
        let p = (w[0] / radius).clamp(-1.0, 1.0).asin();
        let q = (w[1] / radius).clamp(-1.0, 1.0).asin();
        let len = q - p;
        if len <= 0.0 {
            continue;
        }
        for m in 0..PANELS {
            let u0 = m as f64 / PANELS as f64;
            let du = 1.0 / PANELS as f64;
            for (&v, &wt) in nodes.iter().zip(weights.iter()) {
                let u = u0 + du * v;
                // Smoothstep map: dθ/du = 6u(1-u) vanishes at both ends of the piece.
                let th = p + len * u * u * (3.0 - 2.0 * u);
                let jac = len * 6.0 * u * (1.0 - u) * du;
                let rho = radius * th.cos(); // also dz/dθ
                total += wt * jac * rho * disk_rect_area(rho, a[0], b[0], a[1], b[1]);
            }
        }
    }
    total
}

/// Exact area of the disk of radius `rho` centred at the origin inside the rectangle
/// `[x0, x1] × [y0, y1]`.
///
/// Integrates the clipped chord `min(y1, s) - max(y0, -s)`, `s = sqrt(ρ² - x²)`, over x
/// piecewise: between the x where `s` crosses `|y0|` or `|y1|` each bound is either a
/// constant or `±s`, and `∫ s dx = (x s + ρ² asin(x/ρ)) / 2` is closed form.
pub fn disk_rect_area(rho: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    if rho <= 0.0 || y0 >= rho || y1 <= -rho || y0 >= y1 {
        return 0.0;
    }
    let xa = x0.max(-rho);
    let xb = x1.min(rho);
    if xa >= xb {
        return 0.0;
    }
    let r2 = rho * rho;
    let chord_half = |x: f64| (r2 - x * x).max(0.0).sqrt();
    let prim = |x: f64| 0.5 * (x * chord_half(x) + r2 * (x / rho).clamp(-1.0, 1.0).asin());

    let mut breaks = [0.0; 6];
    breaks[0] = xa;
    breaks[1] = xb;
    let mut n = 2;
    for &y in &[y0, y1] {
        if y.abs() < rho {
            let x = (r2 - y * y).sqrt();
            for c in [-x, x] {
                if c > xa && c < xb {
                    breaks[n] = c;
                    n += 1;
                }
            }
        }
    }
    let breaks = &mut breaks[..n];
    breaks.sort_by(f64::total_cmp);

    let mut area = 0.0;
    for w in breaks.windows(2) {
        let (p, q) = (w[0], w[1]);
        if q <= p {
            continue;
        }
        // Which bound is active is constant on the piece; decide it at the midpoint.
        let s_mid = chord_half(0.5 * (p + q));
        let s_int = prim(q) - prim(p);
        let (upper_mid, upper_int) = if s_mid < y1 {
            (s_mid, s_int)
        } else {
            (y1, y1 * (q - p))
        };
        let (lower_mid, lower_int) = if -s_mid > y0 {
            (-s_mid, -s_int)
        } else {
            (y0, y0 * (q - p))
        };
        if upper_mid > lower_mid {
            area += upper_int - lower_int;
        }
    }
    area.max(0.0)
}

/// Gauss–Legendre nodes and weights on [0, 1], computed once by Newton iteration on the
/// Legendre polynomial (to machine precision; avoids a hand-typed table).
fn gauss_legendre() -> &'static ([f64; GL_POINTS], [f64; GL_POINTS]) {
    static RULE: OnceLock<([f64; GL_POINTS], [f64; GL_POINTS])> = OnceLock::new();
    RULE.get_or_init(|| {
        let n = GL_POINTS;
        let mut nodes = [0.0; GL_POINTS];
        let mut weights = [0.0; GL_POINTS];
        for i in 0..n {
            // Chebyshev-like initial guess for the i-th root on [-1, 1].
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let kf = k as f64;
                    let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            nodes[i] = 0.5 * (1.0 - x);
            weights[i] = 1.0 / ((1.0 - x * x) * dp * dp);
        }
        (nodes, weights)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn win(lo: [f64; 3], hi: [f64; 3]) -> Window {
        Window { lo, hi }
    }
    fn sphere_vol(r: f64) -> f64 {
        4.0 / 3.0 * PI * r.powi(3)
    }
    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    #[test]
    fn random_battery_of_cuts_matches_closed_forms() {
        // (1) 300 random caps/slabs along a random axis forced through the quadrature,
        // against the closed form; (2) 30 random 3×3×3 partitions of space around a
        // randomly placed sphere (most pieces cut by two or three axes), whose pieces must
        // sum to the sphere. Measured worst relative error 2.6e-11; tolerance 1e-9.
        use crate::analysis::test_util::Rng;
        let mut rng = Rng::new(1);
        let mut worst = 0.0f64;
        for _ in 0..300 {
            let lo = -1.0 + 2.0 * rng.uniform();
            let hi = lo + (1.0 - lo) * rng.uniform();
            let k = ((rng.uniform() * 3.0) as usize).min(2);
            let (mut a, mut b) = ([-1.0; 3], [1.0; 3]);
            a[k] = lo;
            b[k] = hi;
            worst = worst.max(rel(quadrature_volume(1.0, a, b), slab_volume(1.0, lo, hi)));
        }
        for _ in 0..30 {
            let c = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) - Vec3::repeat(0.5);
            let planes: Vec<[f64; 4]> = (0..3)
                .map(|_| {
                    [
                        -5.0,
                        -0.95 + 0.9 * rng.uniform(),
                        0.05 + 0.9 * rng.uniform(),
                        5.0,
                    ]
                })
                .collect();
            let mut total = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    for l in 0..3 {
                        let w = win(
                            [planes[0][i], planes[1][j], planes[2][l]],
                            [planes[0][i + 1], planes[1][j + 1], planes[2][l + 1]],
                        );
                        total += sphere_box_volume(c, 1.0, &w);
                    }
                }
            }
            worst = worst.max(rel(total, sphere_vol(1.0)));
        }
        assert!(worst < 1e-9, "worst relative error {worst:.2e}");
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        // A 16-point rule is exact up to degree 31; ∫_0^1 u^k du = 1/(k+1).
        let (x, w) = gauss_legendre();
        for k in [0, 1, 5, 17, 31] {
            let s: f64 = x.iter().zip(w).map(|(&u, &wt)| wt * u.powi(k)).sum();
            assert!(rel(s, 1.0 / (k as f64 + 1.0)) < 1e-13, "degree {k}: {s}");
        }
    }

    #[test]
    fn disk_rect_area_closed_forms() {
        let r: f64 = 1.3;
        // Fully inside, half, quarter.
        assert!(rel(disk_rect_area(r, -2.0, 2.0, -2.0, 2.0), PI * r * r) < 1e-14);
        assert!(rel(disk_rect_area(r, 0.0, 2.0, -2.0, 2.0), PI * r * r / 2.0) < 1e-14);
        assert!(rel(disk_rect_area(r, 0.0, 2.0, 0.0, 2.0), PI * r * r / 4.0) < 1e-14);
        // Circular segment beyond the line x = d: ρ² acos(d/ρ) - d sqrt(ρ² - d²).
        let d = 0.4;
        let seg = r * r * (d / r).acos() - d * (r * r - d * d).sqrt();
        assert!(rel(disk_rect_area(r, d, 5.0, -5.0, 5.0), seg) < 1e-13);
        assert!(rel(disk_rect_area(r, -5.0, 5.0, -5.0, -d), seg) < 1e-13);
        // Square inscribed in the disk: its own area.
        let h = r / 2f64.sqrt();
        assert!(rel(disk_rect_area(r, -h, h, -h, h), 2.0 * r * r) < 1e-13);
        // Disjoint.
        assert_eq!(disk_rect_area(r, 1.4, 2.0, -1.0, 1.0), 0.0);
    }

    #[test]
    fn sphere_fully_inside_and_outside() {
        let r = 2.5e-5;
        let w = win([0.0; 3], [1e-3; 3]);
        let v = sphere_box_volume(Vec3::new(5e-4, 5e-4, 5e-4), r, &w);
        assert!(rel(v, sphere_vol(r)) < 1e-14);
        // Outside, also exactly touching a face from outside.
        assert_eq!(sphere_box_volume(Vec3::new(2e-3, 5e-4, 5e-4), r, &w), 0.0);
        assert_eq!(sphere_box_volume(Vec3::new(-r, 5e-4, 5e-4), r, &w), 0.0);
        // Degenerate input counts nothing rather than panicking.
        assert_eq!(sphere_box_volume(Vec3::new(f64::NAN, 0.0, 0.0), r, &w), 0.0);
        assert_eq!(sphere_box_volume(Vec3::new(5e-4, 5e-4, 5e-4), -r, &w), 0.0);
    }

    #[test]
    fn sphere_cut_by_one_plane_is_a_cap() {
        let r = 1.0;
        let w = win([-10.0; 3], [10.0, 10.0, 0.0]);
        for &zc in &[-0.9, -0.3, 0.0, 0.45, 0.99] {
            // Plane z = 0, centre at zc: cap height h = R - zc below the plane.
            let h: f64 = r - zc;
            let cap = PI * h * h * (3.0 * r - h) / 3.0;
            let v = sphere_box_volume(Vec3::new(0.0, 0.0, zc), r, &w);
            assert!(rel(v, cap) < 1e-13, "zc={zc}: {v} vs {cap}");
        }
    }

    #[test]
    fn quadrature_path_matches_closed_forms() {
        // Force the quadrature on one-axis cuts (caps and slabs along x, y or z), where the
        // closed form is known: tests the kink handling and the smoothstep map.
        let r = 1.0;
        let cases = [
            (-1.0, 0.3),
            (-0.7, 1.0),
            (-0.2, 0.65),
            (0.9, 1.0),
            (-1.0, 1.0),
        ];
        for &(lo, hi) in &cases {
            let exact = slab_volume(r, lo, hi);
            for k in 0..3 {
                let mut a = [-r; 3];
                let mut b = [r; 3];
                a[k] = lo;
                b[k] = hi;
                let q = quadrature_volume(r, a, b);
                assert!(
                    rel(q, exact) < 1e-10,
                    "axis {k} [{lo},{hi}]: {q} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn two_planes_through_centre_give_a_quarter() {
        let r = 3.0e-5;
        let c = Vec3::new(1e-4, 2e-4, 3e-4);
        let pairs = [(0, 1), (0, 2), (1, 2)];
        for &(i, j) in &pairs {
            let mut lo = [-1.0; 3];
            lo[i] = c[i];
            lo[j] = c[j];
            let v = sphere_box_volume(c, r, &win(lo, [1.0; 3]));
            assert!(rel(v, sphere_vol(r) / 4.0) < 1e-10, "axes {i},{j}: {v}");
        }
    }

    #[test]
    fn corner_gives_an_eighth() {
        let r = 1.7;
        let c = Vec3::new(0.5, -0.25, 2.0);
        let v = sphere_box_volume(c, r, &win([c.x, c.y, c.z], [9.0; 3]));
        assert!(rel(v, sphere_vol(r) / 8.0) < 1e-10, "{v}");
        let v = sphere_box_volume(c, r, &win([-9.0; 3], [c.x, c.y, c.z]));
        assert!(rel(v, sphere_vol(r) / 8.0) < 1e-10, "{v}");
    }

    #[test]
    fn pieces_of_a_partition_sum_to_the_sphere() {
        // Cut space into 4×4×4 boxes by planes at arbitrary offsets; the pieces (most cut
        // by two or three axes) must add up to the whole sphere.
        let r = 1.0;
        let c = Vec3::new(0.1234, -0.0567, 0.31);
        let planes = [
            [-5.0, -0.61, 0.05, 0.77, 5.0],
            [-5.0, -0.33, 0.21, 0.92, 5.0],
            [-5.0, -0.85, -0.12, 0.48, 5.0],
        ];
        let mut total = 0.0;
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..4 {
                    let w = win(
                        [planes[0][i], planes[1][j], planes[2][k]],
                        [planes[0][i + 1], planes[1][j + 1], planes[2][k + 1]],
                    );
                    total += sphere_box_volume(c, r, &w);
                }
            }
        }
        assert!(rel(total, sphere_vol(r)) < 1e-10, "{total}");
    }

    #[test]
    fn generic_cut_matches_brute_force() {
        // A sphere cut by five faces, against a 200k-point midpoint rule in z of the exact
        // cross-section (independent of the kink splitting; its error is ~1e-9 here).
        let r = 1.0;
        let (a, b) = ([-0.4, -1.0, -0.7], [0.8, 0.35, 0.9]);
        let q = quadrature_volume(r, a, b);
        let n = 200_000;
        let dz = (b[2] - a[2]) / n as f64;
        let brute: f64 = (0..n)
            .map(|i| {
                let z: f64 = a[2] + (i as f64 + 0.5) * dz;
                disk_rect_area((r * r - z * z).sqrt(), a[0], b[0], a[1], b[1]) * dz
            })
            .sum();
        assert!(rel(q, brute) < 1e-8, "{q} vs {brute}");
    }
}
