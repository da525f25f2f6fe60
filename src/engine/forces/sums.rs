//! What the pairs and walls add to each owned particle, kept only near the block being
//! evaluated: a ring of sums for the owned particles from the block's first one on (the
//! window), and a side store for the few partners further on.
//!
//! At a million spheres a sum per particle held is 64 MB that every step reads, clears
//! and writes back, though most particles in a pouring bed have no contact in reach. A
//! block's pairs only ever add to owned particles at or after the block's first one (its
//! pairs' lower ids are in the block, or a ghost's lower id lies in it), so the window
//! slides forward block by block and the ring, a few hundred kB, stays in cache. A
//! partner beyond the window (a jump of the Z-order curve) adds into the side store;
//! when the window reaches it, its partial sum moves into the ring, and later shares add
//! on to it there: every particle still adds its shares into one running sum in the same
//! order, so the results are the same bits as with a sum per particle held. Ghosts' sums
//! are never read: they all go to one sink.

use super::contacts::Acc;
use std::ops::Range;

/// Owned particles the ring holds by default when the evaluation runs in blocks
/// (`neighbor.sum_window`): a power of two, and a multiple of the block size so that a
/// block's slots are contiguous.
#[cfg(test)]
const RING: usize = 8 * super::BLOCK;

#[derive(Debug, Clone, Default)]
pub(super) struct Sums {
    /// Slot `k & mask` holds owned particle k's sum while k is in the window.
    ring: Vec<Acc>,
    mask: usize,
    /// The window: owned particles `lo .. lo + span`.
    lo: usize,
    span: usize,
    n_owned: usize,
    /// Sums of owned particles beyond the window (zero elsewhere), and which are not zero.
    /// Plain arrays, allocated zeroed, so that only the pages of particles that ever had a
    /// far share take memory.
    far: Vec<[f64; 8]>,
    far_marks: Vec<u64>,
    /// Where the ghosts' shares go.
    sink: Acc,
}

impl Sums {
    /// Start an evaluation of `n_owned` particles, `blocked` (the window then spans
    /// `window` particles: a power of two, a multiple of the block size) or in one block
    /// (it spans them all). Every sum starts at zero: the last evaluation's per-particle
    /// passes cleared the ring slots they read and the window's advance emptied the side
    /// store.
    pub(super) fn start(&mut self, n_owned: usize, blocked: bool, window: usize) {
        debug_assert!(window.is_power_of_two());
        let size = if blocked {
            window
        } else {
            n_owned.next_power_of_two()
        };
        if self.ring.len() < size {
            self.ring.resize(size, Acc::default());
        }
        self.mask = size - 1;
        self.n_owned = n_owned;
        self.lo = 0;
        self.span = size.min(n_owned);
        if size < n_owned && self.far.len() < n_owned {
            // All zero (see above): a new zeroed allocation loses nothing.
            self.far = vec![[0.0; 8]; n_owned];
            self.far_marks = vec![0; n_owned.div_ceil(64)];
        }
        self.sink = Acc::default();
        debug_assert!(self.far_marks.iter().all(|&w| w == 0));
    }

    /// Add `share` to particle `k`'s running sum (owned: at or after the window's first
    /// particle; any index at or beyond the owned ones is a ghost).
    #[inline(always)]
    pub(super) fn add(&mut self, k: usize, share: &[f64; 8]) {
        let sum = if k.wrapping_sub(self.lo) < self.span {
            &mut self.ring[k & self.mask].0
        } else if k < self.n_owned {
            debug_assert!(k >= self.lo, "a share for a particle whose pass has run");
            self.far_marks[k / 64] |= 1 << (k % 64);
            &mut self.far[k]
        } else {
            &mut self.sink.0
        };
        for (a, b) in sum.iter_mut().zip(share) {
            *a += b;
        }
    }

    /// Whether the owned particles outnumber the ring: their rows and sums then do not
    /// all fit in a core's cache, and the pair passes ask for them ahead.
    #[inline(always)]
    pub(super) fn beyond_cache(&self) -> bool {
        self.mask + 1 < self.n_owned
    }

    /// Ask for particle `k`'s sum ahead of [`Sums::add`]: one in the side store is far
    /// away in memory (the ring is in cache).
    #[inline(always)]
    pub(super) fn prefetch(&self, k: usize) {
        if k.wrapping_sub(self.lo) >= self.span && k < self.n_owned {
            super::pairs::prefetch(&self.far[k]);
        }
    }

    /// The sums of the owned particles `owned` (a block at the window's start), for their
    /// per-particle pass, which clears them.
    pub(super) fn block(&mut self, owned: Range<usize>) -> &mut [Acc] {
        debug_assert!(owned.start == self.lo && owned.len() <= self.span);
        let s = owned.start & self.mask;
        &mut self.ring[s..s + owned.len()]
    }

    /// Move the window on to start at `lo` (the end of the block whose pass has run): the
    /// slots of that block now hold the particles the window newly covers, starting from
    /// their partial sums in the side store, if any.
    pub(super) fn advance(&mut self, lo: usize) {
        let old_end = self.lo + self.span;
        let size = self.mask + 1;
        self.lo = lo;
        self.span = size.min(self.n_owned - lo);
        let new_end = lo + self.span;
        if old_end >= new_end {
            return;
        }
        let (first_word, last_word) = (old_end / 64, (new_end - 1) / 64);
        for w in first_word..=last_word {
            let mut bits = self.far_marks[w];
            if bits == 0 {
                continue;
            }
            let base = w * 64;
            // Only the marks within the newly covered particles are taken.
            let lo_bit = old_end.saturating_sub(base).min(64);
            let hi_bit = (new_end - base).min(64);
            let range_mask = mask_bits(lo_bit, hi_bit);
            bits &= range_mask;
            self.far_marks[w] &= !range_mask;
            while bits != 0 {
                let k = base + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                self.ring[k & self.mask] = Acc(std::mem::take(&mut self.far[k]));
            }
        }
    }
}

/// Bits lo..hi of a word.
fn mask_bits(lo: usize, hi: usize) -> u64 {
    let upto = |b: usize| if b >= 64 { u64::MAX } else { (1u64 << b) - 1 };
    upto(hi) & !upto(lo)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Shares added in a fixed order through a window that slides in blocks give the
    /// same running sums as one sum per particle: checked against a plain array for
    /// shares to partners near and far along the index, and ghosts.
    #[test]
    fn sliding_window_sums_equal_plain_sums() {
        let n = 3 * RING + 517;
        let n_held = n + 300;
        let block = super::super::BLOCK;
        let mut sums = Sums::default();
        let mut seed = 12345u64;
        let mut rand = move |m: usize| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize % m
        };
        for round in 0..2 {
            let mut plain = vec![Acc::default(); n_held];
            let mut got = vec![Acc::default(); n];
            sums.start(n, true, RING);
            let mut lo = 0;
            while lo < n {
                let hi = (lo + block).min(n);
                for i in lo..hi {
                    for _ in 0..rand(4) {
                        // Mostly near partners, some far, some ghosts.
                        let j = match rand(10) {
                            0 => n + rand(300),
                            1 => (i + rand(n - i)).max(i),
                            _ => (i + 1 + rand(2 * block)).min(n_held - 1),
                        };
                        let share: [f64; 8] =
                            std::array::from_fn(|c| (rand(1000) as f64 - 500.0) * 1e-3 + c as f64);
                        let neg = share.map(|v| -v * 0.7);
                        for (k, v) in [(i, &share), (j, &neg)] {
                            plain[k].0.iter_mut().zip(v).for_each(|(a, b)| *a += b);
                            sums.add(k, v);
                        }
                    }
                }
                for (k, s) in (lo..hi).zip(sums.block(lo..hi)) {
                    got[k] = std::mem::take(s);
                }
                sums.advance(hi);
                lo = hi;
            }
            for k in 0..n {
                assert_eq!(
                    got[k].0.map(f64::to_bits),
                    plain[k].0.map(f64::to_bits),
                    "round {round}, particle {k}"
                );
            }
            assert!(sums.far_marks.iter().all(|&w| w == 0));
            assert!(sums.ring.iter().all(|a| a.0 == [0.0; 8]));
        }
        // One block over everything: the ring spans all.
        sums.start(n, false, RING);
        assert_eq!(sums.span, n);
    }
}
