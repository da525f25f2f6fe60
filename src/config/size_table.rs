//! A size distribution given as a table (`particles.distribution = "table"`): diameters
//! with the cumulative fraction at each row, or with the fraction of the class between
//! the row before and this one, by number or by volume, optionally truncated to
//! [min_diameter, max_diameter].
//!
//! Across a class the fraction given grows linearly in d: the density of the weighting
//! given is constant over the class (how a table read with linear interpolation is
//! meant). Spheres are drawn one at a time, so by number: over a class given by volume
//! the number density is that constant volume density divided by each sphere's volume,
//! ∝ d⁻³, and the class holds its volume fraction × ∫d⁻³ / width of the spheres,
//! normalised over the classes. Over a class given by number it is constant in d.

use super::size_law::SizeLaw;

/// Sums of the fractions (the last cumulative, or the classes' total) this far from 1
/// are refused: a table in percent, or one with rows missing. Closer ones are taken as
/// the rounding of a measured table and normalised.
pub const SUM_TOLERANCE: f64 = 1e-3;

/// The most rows a table may have (a laser-diffraction table has about 100).
pub const MAX_ROWS: usize = 100_000;

/// A table's classes as the number-weighted distribution the spheres are drawn from.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeTable {
    /// Class k spans edges[k] .. edges[k+1] (m), every class holding spheres.
    edges: Vec<f64>,
    /// The number fraction of the spheres below each edge: 0 at the first, 1 at the last.
    below: Vec<f64>,
    /// The number density over a class is ∝ d^power: 0 (given by number) or -3 (by volume).
    power: i32,
}

/// ∫ₐᵇ x^q dx.
fn power_integral(q: i32, a: f64, b: f64) -> f64 {
    if q == -1 {
        (b / a).ln()
    } else {
        let e = q + 1;
        (b.powi(e) - a.powi(e)) / e as f64
    }
}

/// What is wrong with a table's rows ([diameter (m), fraction]), as (row, message): at
/// least two rows, finite numbers, diameters > 0 and increasing, fractions >= 0, the
/// first 0 (nothing lies below the first diameter), a cumulative that never decreases
/// and ends at 1, or class fractions that sum to 1 (both within [`SUM_TOLERANCE`]).
pub fn check_rows(rows: &[[f64; 2]], cumulative: bool) -> Result<(), (usize, String)> {
    if rows.len() < 2 {
        return Err((
            rows.len().saturating_sub(1),
            format!(
                "a table needs at least two rows (the edges of one class), got {}",
                rows.len()
            ),
        ));
    }
    if rows.len() > MAX_ROWS {
        return Err((MAX_ROWS, format!("more than {MAX_ROWS} rows")));
    }
    let mut total = 0.0;
    for (k, &[d, f]) in rows.iter().enumerate() {
        if !(d.is_finite() && f.is_finite()) {
            return Err((k, "a value that is not a finite number".into()));
        }
        if d <= 0.0 {
            return Err((k, format!("diameter {d:e} m must be > 0")));
        }
        if f < 0.0 {
            return Err((k, format!("fraction {f} must be >= 0")));
        }
        if k > 0 && d <= rows[k - 1][0] {
            return Err((
                k,
                format!(
                    "diameter {d:e} m is not larger than the row before ({:e} m): diameters must increase",
                    rows[k - 1][0]
                ),
            ));
        }
        if cumulative && k > 0 && f < rows[k - 1][1] {
            return Err((
                k,
                format!(
                    "cumulative fraction {f} is below the row before ({}): a cumulative fraction cannot decrease",
                    rows[k - 1][1]
                ),
            ));
        }
        total = if cumulative { f } else { total + f };
    }
    if rows[0][1] != 0.0 {
        let what = if cumulative {
            "the cumulative fraction at the smallest diameter must be 0 (add a first row at a diameter with nothing below it)"
        } else {
            "the first row is the lower edge of the smallest class and has fraction 0 (each row gives the class between the row before and itself)"
        };
        return Err((0, format!("fraction {}: {what}", rows[0][1])));
    }
    if (total - 1.0).abs() > SUM_TOLERANCE {
        let what = if cumulative {
            "the last cumulative fraction"
        } else {
            "the class fractions sum to"
        };
        let hint = if (total - 100.0).abs() <= 100.0 * SUM_TOLERANCE {
            " (percent? a CSV says so in its header: `percent`)"
        } else {
            ""
        };
        return Err((
            rows.len() - 1,
            format!("{what} {total}, not 1 (within {SUM_TOLERANCE}){hint}"),
        ));
    }
    Ok(())
}

impl SizeTable {
    /// The spheres of checked `rows` ([`check_rows`]) in the weighting given, truncated to
    /// `lo` <= d <= `hi`; an error if no class holds spheres there.
    pub fn new(
        rows: &[[f64; 2]],
        cumulative: bool,
        volume: bool,
        lo: f64,
        hi: f64,
    ) -> Result<SizeTable, String> {
        let power = if volume { -3 } else { 0 };
        // Each class cut to [lo, hi], with its fraction of the spheres (by number) kept.
        let mut classes: Vec<(f64, f64, f64)> = Vec::new();
        for k in 0..rows.len() - 1 {
            let (d0, d1) = (rows[k][0], rows[k + 1][0]);
            let given = if cumulative {
                rows[k + 1][1] - rows[k][1]
            } else {
                rows[k + 1][1]
            };
            let (a, b) = (d0.max(lo), d1.min(hi));
            if b <= a || given <= 0.0 {
                continue;
            }
            // The given density given / (d1 - d0) over [a, b]; by volume, divided by d³.
            let weight = given / (d1 - d0) * power_integral(power, a, b);
            classes.push((a, b, weight));
        }
        let total: f64 = classes.iter().map(|c| c.2).sum();
        if classes.is_empty() || total <= 0.0 {
            return Err(format!(
                "no class of the table holds spheres between {lo:e} and {hi:e} m"
            ));
        }
        // Classes with nothing between them keep their own edges: an empty gap is a class
        // of no spheres.
        let mut edges = vec![classes[0].0];
        let mut below = vec![0.0];
        let mut sum = 0.0;
        for &(a, b, w) in &classes {
            if a > *edges.last().unwrap() {
                edges.push(a);
                below.push(sum / total);
            }
            sum += w;
            edges.push(b);
            below.push(sum / total);
        }
        *below.last_mut().unwrap() = 1.0;
        Ok(SizeTable {
            edges,
            below,
            power,
        })
    }

    /// The number of classes (gaps without spheres included).
    pub fn classes(&self) -> usize {
        self.edges.len() - 1
    }

    /// The diameter of two uniform draws in [0, 1): `u` picks the class by its number
    /// fraction, `v` the place in it by the class's density (inverted in closed form).
    pub fn sample(&self, u: f64, v: f64) -> f64 {
        let k = (self.below.partition_point(|&c| c <= u).max(1) - 1).min(self.classes() - 1);
        let (a, b) = (self.edges[k], self.edges[k + 1]);
        let d = if self.power == 0 {
            a + v * (b - a)
        } else {
            let (ia, ib) = (1.0 / (a * a), 1.0 / (b * b));
            1.0 / (ia - v * (ia - ib)).sqrt()
        };
        d.clamp(a, b)
    }

    /// Σ over the classes of the number in the class times E[d^extra] over its part
    /// below `d`.
    fn partial(&self, d: f64, extra: i32) -> f64 {
        let mut s = 0.0;
        for k in 0..self.classes() {
            let (a, b) = (self.edges[k], self.edges[k + 1]);
            let n = self.below[k + 1] - self.below[k];
            if a >= d || n == 0.0 {
                continue;
            }
            let top = b.min(d);
            s += n * power_integral(self.power + extra, a, top) / power_integral(self.power, a, b);
        }
        s
    }
}

impl SizeLaw for SizeTable {
    fn cdf(&self, d: f64, volume: bool) -> f64 {
        let extra = if volume { 3 } else { 0 };
        let hi = self.edges[self.classes()];
        (self.partial(d, extra) / self.partial(hi, extra)).clamp(0.0, 1.0)
    }

    fn moment(&self, k: i32) -> f64 {
        self.partial(self.edges[self.classes()], k)
    }

    fn bounds(&self) -> (f64, f64) {
        (self.edges[0], self.edges[self.classes()])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_class_by_volume_holds_spheres_by_d_to_the_minus_three() {
        // One class 10..20 µm by volume: the number cdf is (a⁻² - d⁻²) / (a⁻² - b⁻²),
        // the volume cdf linear in d.
        let t = SizeTable::new(&[[10e-6, 0.0], [20e-6, 1.0]], true, true, 0.0, 1.0).unwrap();
        let d = 15e-6f64;
        let n = (1.0 / 100e-12 - 1.0 / (d * d)) / (1.0 / 100e-12 - 1.0 / 400e-12);
        assert!((t.cdf(d, false) - n).abs() < 1e-12);
        assert!((t.cdf(d, true) - 0.5).abs() < 1e-12);
        // The median draw v = 0.5 falls at the number median.
        assert!((t.cdf(t.sample(0.3, 0.5), false) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn truncation_cuts_classes_and_keeps_their_density() {
        let rows = [[10e-6, 0.0], [20e-6, 0.5], [30e-6, 1.0]];
        let t = SizeTable::new(&rows, true, false, 15e-6, 25e-6).unwrap();
        assert_eq!(t.bounds(), (15e-6, 25e-6));
        assert!((t.cdf(20e-6, false) - 0.5).abs() < 1e-12);
        assert!((t.moment(1) - 20e-6).abs() < 1e-18);
        assert!(SizeTable::new(&rows, true, false, 31e-6, 40e-6).is_err());
    }

    #[test]
    fn empty_classes_are_never_drawn() {
        let rows = [[10e-6, 0.0], [20e-6, 0.5], [30e-6, 0.5], [40e-6, 1.0]];
        let t = SizeTable::new(&rows, true, false, 0.0, 1.0).unwrap();
        for i in 0..1000 {
            let d = t.sample(i as f64 / 1000.0, 0.5);
            assert!(!(20e-6 < d && d < 30e-6), "{d}");
        }
    }
}
