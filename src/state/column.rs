//! Storage of one per-particle column, seen through one trait so that the operations on
//! whole particles (reorder, filter, truncate, pack into a message, append from one) are
//! written once for every column.
//!
//! A column holds `width()` f64 values per particle (ids travel as f64 bit patterns).
//! Packing is row-major per column: the values of the listed rows one after another.

use crate::physics::Vec3;

/// What every per-particle column can do.
pub trait Column {
    /// f64 values per particle.
    fn width(&self) -> usize;
    fn rows(&self) -> usize;
    fn truncate(&mut self, n: usize);
    /// Keep row k where `keep[k]`.
    fn retain(&mut self, keep: &[bool]);
    /// New row k is old row `perm[k]` (`perm` covers every row).
    fn permute(&mut self, perm: &[usize]);
    /// Append the values of rows `rows` to `out`.
    fn pack(&self, rows: &[u32], out: &mut Vec<f64>);
    /// Append the values of rows `lo..hi` to `out`.
    fn pack_range(&self, lo: usize, hi: usize, out: &mut Vec<f64>);
    /// Overwrite rows `at..` with `values` (a whole number of rows).
    fn unpack(&mut self, at: usize, values: &[f64]);
    /// Append `n` rows of zeros.
    fn grow(&mut self, n: usize);
}

fn retain_by<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = 0;
    v.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}

fn permute_by<T: Copy>(v: &mut Vec<T>, perm: &[usize]) {
    let old = std::mem::take(v);
    *v = perm.iter().map(|&k| old[k]).collect();
}

/// `Column` for a `Vec` of a type of `$w` f64 values: `$to` turns a `&T` into its values,
/// `$from` a slice of `$w` values into a `T`.
macro_rules! vec_column {
    ($t:ty, $w:expr, $zero:expr, |$x:ident| $to:expr, |$s:ident| $from:expr) => {
        impl Column for Vec<$t> {
            fn width(&self) -> usize {
                $w
            }
            fn rows(&self) -> usize {
                self.len()
            }
            fn truncate(&mut self, n: usize) {
                Vec::truncate(self, n)
            }
            fn retain(&mut self, keep: &[bool]) {
                retain_by(self, keep)
            }
            fn permute(&mut self, perm: &[usize]) {
                permute_by(self, perm)
            }
            fn pack(&self, rows: &[u32], out: &mut Vec<f64>) {
                for &k in rows {
                    let $x = &self[k as usize];
                    out.extend_from_slice(&$to);
                }
            }
            fn pack_range(&self, lo: usize, hi: usize, out: &mut Vec<f64>) {
                for $x in &self[lo..hi] {
                    out.extend_from_slice(&$to);
                }
            }
            fn unpack(&mut self, at: usize, values: &[f64]) {
                for (slot, $s) in self[at..].iter_mut().zip(values.chunks_exact($w)) {
                    *slot = $from;
                }
            }
            fn grow(&mut self, n: usize) {
                self.resize(self.len() + n, $zero);
            }
        }
    };
}

vec_column!(f64, 1, 0.0, |x| [*x], |s| s[0]);
// Global ids travel as f64 bit patterns.
vec_column!(u64, 1, 0, |x| [f64::from_bits(*x)], |s| s[0].to_bits());
vec_column!(Vec3, 3, Vec3::zeros(), |x| [x.x, x.y, x.z], |s| Vec3::new(
    s[0], s[1], s[2]
));

/// A column of `width` f64 per particle, stored flat: a history whose size the contact
/// law decides (e.g. one tangential displacement per wall).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Flat {
    pub width: usize,
    pub data: Vec<f64>,
}

impl Flat {
    pub fn new(width: usize) -> Flat {
        Flat {
            width,
            data: Vec::new(),
        }
    }

    /// The values of row k.
    #[inline(always)]
    pub fn row(&self, k: usize) -> &[f64] {
        &self.data[k * self.width..(k + 1) * self.width]
    }

    #[inline(always)]
    pub fn row_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.data[k * self.width..(k + 1) * self.width]
    }
}

impl Column for Flat {
    fn width(&self) -> usize {
        self.width
    }
    fn rows(&self) -> usize {
        self.data.len().checked_div(self.width).unwrap_or(0)
    }
    fn truncate(&mut self, n: usize) {
        self.data.truncate(n * self.width)
    }
    fn retain(&mut self, keep: &[bool]) {
        if self.width == 0 {
            return;
        }
        let w = self.width;
        let mut out = Vec::with_capacity(self.data.len());
        for (row, &k) in self.data.chunks_exact(w).zip(keep) {
            if k {
                out.extend_from_slice(row);
            }
        }
        self.data = out;
    }
    fn permute(&mut self, perm: &[usize]) {
        let w = self.width;
        let old = std::mem::take(&mut self.data);
        self.data = perm
            .iter()
            .flat_map(|&k| old[k * w..(k + 1) * w].iter().copied())
            .collect();
    }
    fn pack(&self, rows: &[u32], out: &mut Vec<f64>) {
        for &k in rows {
            out.extend_from_slice(self.row(k as usize));
        }
    }
    fn pack_range(&self, lo: usize, hi: usize, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.data[lo * self.width..hi * self.width]);
    }
    fn unpack(&mut self, at: usize, values: &[f64]) {
        let o = at * self.width;
        self.data[o..o + values.len()].copy_from_slice(values);
    }
    fn grow(&mut self, n: usize) {
        self.data.resize(self.data.len() + n * self.width, 0.0);
    }
}
