//! The realised size distribution of a bed: d10, d50, d90, mean and span, weighted by
//! number and by volume, as laser diffraction reports them (volume-weighted, a sphere
//! counts as d³).
//!
//! The quantiles come from a histogram of [`BINS`] bins in ln d between the bed's
//! smallest and largest diameter, reduced over the ranks as integer counts, with linear
//! interpolation in ln d within the bin that crosses the fraction: within (d_max/d_min)^(1/BINS)
//! of the sorted sample's quantile (0.03% for a size ratio of 3), and the same bits on any
//! rank count. A bin's volume is its count × the cube of its centre. The means are exact
//! sums: the number mean Σd/N and the volume-weighted mean D[4,3] = Σd⁴/Σd³.

use super::exact::ExactSum;
use super::reduce::{exact_values, Reduce};
use serde::Serialize;

/// Bins of the histogram the quantiles are read from.
pub const BINS: usize = 4096;

/// One weighting's figures of a size distribution (m; span (d90 - d10)/d50 is a ratio).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Weighted {
    pub d10_m: f64,
    pub d50_m: f64,
    pub d90_m: f64,
    pub mean_m: f64,
    pub span: f64,
}

impl Weighted {
    /// From the three quantiles and the mean (m); the span follows.
    pub fn new(d10: f64, d50: f64, d90: f64, mean: f64) -> Weighted {
        Weighted {
            d10_m: d10,
            d50_m: d50,
            d90_m: d90,
            mean_m: mean,
            span: (d90 - d10) / d50,
        }
    }

    /// One line, as `granpack check` shows it.
    pub fn text(&self) -> String {
        format!(
            "d10 {:.4e}, d50 {:.4e}, d90 {:.4e}, mean {:.4e} m; span {:.4}",
            self.d10_m, self.d50_m, self.d90_m, self.mean_m, self.span
        )
    }
}

/// The realised distribution by number and by volume.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Realised {
    pub number_weighted: Weighted,
    pub volume_weighted: Weighted,
}

impl Realised {
    /// The figures a distribution's closed form gives (the target beside the sizes drawn).
    pub fn of_law(law: &dyn crate::config::size_law::SizeLaw) -> Realised {
        let by = |volume: bool| {
            let q = |f| law.quantile(f, volume);
            let mean = if volume {
                law.volume_mean()
            } else {
                law.moment(1)
            };
            Weighted::new(q(0.1), q(0.5), q(0.9), mean)
        };
        Realised {
            number_weighted: by(false),
            volume_weighted: by(true),
        }
    }
}

/// The realised distribution of the diameters `d` of every rank (collective: `red`
/// reduces over the ranks; `Alone` for a bed held whole). None for an empty bed.
pub fn realised(red: &dyn Reduce, d: &[f64]) -> Option<Realised> {
    let mut range = [
        -d.iter().cloned().fold(f64::INFINITY, f64::min),
        d.iter().cloned().fold(0.0, f64::max),
    ];
    red.max_f64(&mut range);
    let (lo, hi) = (-range[0], range[1]);
    if !(lo > 0.0 && hi >= lo) {
        return None;
    }
    let (l_lo, width) = (lo.ln(), (hi / lo).ln() / BINS as f64);
    let bin = |x: f64| {
        if width > 0.0 {
            (((x.ln() - l_lo) / width) as usize).min(BINS - 1)
        } else {
            0
        }
    };
    let mut counts = vec![0u64; BINS];
    let mut sums = [ExactSum::new(), ExactSum::new(), ExactSum::new()];
    for &x in d {
        counts[bin(x)] += 1;
        sums[0].add(x);
        sums[1].add(x * x * x);
        sums[2].add(x * x * x * x);
    }
    red.sum_u64(&mut counts);
    let n: u64 = counts.iter().sum();
    let [s1, s3, s4] = <[f64; 3]>::try_from(exact_values(red, &sums)).ok()?;
    let edge = |k: usize| (l_lo + k as f64 * width).exp();
    let centre = |k: usize| (l_lo + (k as f64 + 0.5) * width).exp();
    let number: Vec<f64> = counts.iter().map(|&c| c as f64).collect();
    let volume: Vec<f64> = (0..BINS)
        .map(|k| counts[k] as f64 * centre(k).powi(3))
        .collect();
    let weighted = |w: &[f64], mean: f64| {
        // One size: every quantile is it (exp(ln d) need not give d's bits back).
        let q = |p: f64| {
            if width > 0.0 {
                quantile(w, p, &edge)
            } else {
                lo
            }
        };
        Weighted::new(q(0.1), q(0.5), q(0.9), mean)
    };
    Some(Realised {
        number_weighted: weighted(&number, s1 / n as f64),
        volume_weighted: weighted(&volume, s4 / s3),
    })
}

/// The diameter below which the fraction `p` of the weight `w` (per bin, bin k from
/// `edge(k)` to `edge(k + 1)`) lies, interpolated linearly in ln d within its bin.
fn quantile(w: &[f64], p: f64, edge: &impl Fn(usize) -> f64) -> f64 {
    let total: f64 = w.iter().sum();
    let target = p * total;
    let mut below = 0.0;
    for (k, &wk) in w.iter().enumerate() {
        if wk > 0.0 && below + wk >= target {
            let f = ((target - below) / wk).clamp(0.0, 1.0);
            let (a, b) = (edge(k).ln(), edge(k + 1).ln());
            return (a + f * (b - a)).exp();
        }
        below += wk;
    }
    edge(w.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::reduce::Alone;

    /// Sorted-sample quantile: the smallest d with at least the fraction p of the weight
    /// at or below it.
    fn sample_quantile(d: &[f64], weight: impl Fn(f64) -> f64, p: f64) -> f64 {
        let mut s = d.to_vec();
        s.sort_by(f64::total_cmp);
        let total: f64 = s.iter().map(|&x| weight(x)).sum();
        let mut acc = 0.0;
        for &x in &s {
            acc += weight(x);
            if acc >= p * total {
                return x;
            }
        }
        *s.last().unwrap()
    }

    #[test]
    fn histogram_quantiles_match_the_sorted_sample_within_a_bin() {
        // 10^4 diameters spread evenly in ln d over a size ratio of 3.
        let d: Vec<f64> = (0..10_000)
            .map(|i| 20e-6 * (3.0f64.ln() * (i as f64 + 0.5) / 1e4).exp())
            .collect();
        let r = realised(&Alone, &d).unwrap();
        // One bin is a factor 3^(1/4096) = 1.00027; the sample's own spacing adds as much.
        let tol = 2.0 * 3.0f64.ln() / BINS as f64 + 3.0f64.ln() / 1e4;
        for (p, nq, vq) in [
            (0.1, r.number_weighted.d10_m, r.volume_weighted.d10_m),
            (0.5, r.number_weighted.d50_m, r.volume_weighted.d50_m),
            (0.9, r.number_weighted.d90_m, r.volume_weighted.d90_m),
        ] {
            let n = sample_quantile(&d, |_| 1.0, p);
            let v = sample_quantile(&d, |x| x * x * x, p);
            assert!(
                (nq / n).ln().abs() < tol,
                "number d{}: {nq} vs {n}",
                p * 100.0
            );
            assert!(
                (vq / v).ln().abs() < tol,
                "volume d{}: {vq} vs {v}",
                p * 100.0
            );
        }
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        assert!((r.number_weighted.mean_m / mean - 1.0).abs() < 1e-12);
        let d43 =
            d.iter().map(|x| x.powi(4)).sum::<f64>() / d.iter().map(|x| x.powi(3)).sum::<f64>();
        assert!((r.volume_weighted.mean_m / d43 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn one_size_has_every_quantile_at_it_and_no_span() {
        let r = realised(&Alone, &[50e-6; 7]).unwrap();
        for w in [r.number_weighted, r.volume_weighted] {
            assert_eq!((w.d10_m, w.d50_m, w.d90_m), (50e-6, 50e-6, 50e-6));
            assert_eq!(w.span, 0.0);
        }
        assert!(realised(&Alone, &[]).is_none());
    }
}
