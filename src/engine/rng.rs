//! Counter-based random numbers keyed by (seed, purpose, particle id).
//!
//! Every draw is a pure function of its key and a counter, so the initial state is the
//! same whatever the decomposition, and there is no generator state to checkpoint
//! (HOOMD's `RandomGenerator(Seed, Counter)` idea). The mixer is SplitMix64's finaliser
//! applied to a combination of the key words; it passes as a generator for placement and
//! sizes (uniform bits, no correlations that matter at this scale).

use rand::RngCore;

/// What a stream is for; distinct purposes never share a stream.
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
pub enum Purpose {
    Size = 1,
    Placement = 2,
    Insertion = 3,
    /// Which particle is of which species (one stream for the whole shuffle).
    Species = 4,
    Test = 99,
}

#[inline]
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A stream of random numbers for one (seed, purpose, id).
#[derive(Debug, Clone)]
pub struct KeyedRng {
    key: u64,
    counter: u64,
}

impl KeyedRng {
    pub fn new(seed: u64, purpose: Purpose, id: u64) -> Self {
        let key = mix(mix(mix(seed) ^ (purpose as u64)) ^ id);
        KeyedRng { key, counter: 0 }
    }
}

impl RngCore for KeyedRng {
    fn next_u64(&mut self) -> u64 {
        self.counter += 1;
        mix(self.key ^ mix(self.counter))
    }
    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }
    fn fill_bytes(&mut self, dest: &mut [u8]) {
        for chunk in dest.chunks_mut(8) {
            let b = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&b[..chunk.len()]);
        }
    }
    fn try_fill_bytes(&mut self, dest: &mut [u8]) -> Result<(), rand::Error> {
        self.fill_bytes(dest);
        Ok(())
    }
}
