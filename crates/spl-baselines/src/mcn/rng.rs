//! The SplitMix64 streams of MCN's random draws (the projection's and the
//! network's), documented so that a fixture can replay them.

/// SplitMix64 (Steele, Lea & Flood 2014): `state += 0x9E3779B97F4A7C15`, then
/// the output mix. The projection uses output `k` (counted from 1) of the
/// stream seeded with `seed` for the `k`-th uniform; the network uses the
/// stream seeded with `seed ^ NETWORK_STREAM`. `below(n)` is
/// `(x · n) >> 64`; `unit()` is `(x >> 11) · 2⁻⁵³`.
#[derive(Debug, Clone)]
pub struct McnRng {
    state: u64,
}

/// The network stream's seed offset (`"mcn_netw"` in ASCII).
pub const NETWORK_STREAM: u64 = 0x6D63_6E5F_6E65_7477;

pub(super) const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

pub(super) fn splitmix_mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl McnRng {
    /// The stream seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        McnRng { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN);
        splitmix_mix(self.state)
    }

    /// Uniform in `0..n` (`n ≥ 1`).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}
