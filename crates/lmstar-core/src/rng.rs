//! A small seeded pseudo-random number generator, identical on every platform.
//!
//! Everything random in lmstar (maps, instances, sample selection) draws from [`Rng`], so a seed
//! reproduces a data set bit for bit on any machine and with any version of any dependency.
//! The generator is xoshiro256** (Blackman and Vigna), seeded through SplitMix64; both are
//! written out here from their published definitions, and the tests pin their output streams so
//! that they can never change silently.
//!
//! Independent sub-streams are derived with [`derive()`]: map `m` of a data set seeded with `s`
//! uses `derive(s, m)`, so it can be regenerated on its own without replaying maps `0..m`.

/// The SplitMix64 increment (the golden ratio as a 64-bit fraction).
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 output function (a bijection of `u64`).
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One SplitMix64 step: advances `state` and returns the next output.
#[inline]
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(GOLDEN_GAMMA);
    mix64(*state)
}

/// Derives the seed of sub-stream `stream` of `seed`.
///
/// For a fixed `seed` distinct streams give distinct sub-seeds (and for a fixed `stream`,
/// distinct seeds do), and nearby inputs give unrelated outputs. Derivations nest:
/// `derive(derive(seed, map), n)` is the seed of instance `n` of map `map`.
pub fn derive(seed: u64, stream: u64) -> u64 {
    // Both steps are bijections in `stream` (xor with a constant, then mix64), and in `seed`.
    let key = mix64(seed.wrapping_add(GOLDEN_GAMMA));
    mix64(key ^ mix64(stream.wrapping_mul(GOLDEN_GAMMA).wrapping_add(0x6A09_E667_F3BC_C909)))
}

/// A seeded xoshiro256** generator.
///
/// Not cryptographic. Cloning a generator clones its position in the stream.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator whose state is the first four SplitMix64 outputs from `seed`.
    ///
    /// (The state can never be all zero: SplitMix64's outputs for four distinct counters are
    /// distinct.)
    pub fn new(seed: u64) -> Rng {
        let mut sm = seed;
        let s = [splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm)];
        Rng { s }
    }

    /// Shorthand for `Rng::new(derive(seed, stream))`.
    pub fn from_stream(seed: u64, stream: u64) -> Rng {
        Rng::new(derive(seed, stream))
    }

    /// The next 64 uniformly distributed bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniformly distributed integer in `0..n`, without modulo bias (Lemire's
    /// multiply-and-reject method).
    ///
    /// # Panics
    /// If `n == 0`.
    #[inline]
    pub fn below(&mut self, n: u64) -> u64 {
        assert!(n > 0, "Rng::below(0): the range is empty");
        let mut m = u128::from(self.next_u64()) * u128::from(n);
        let mut low = m as u64;
        if low < n {
            // 2^64 mod n: the number of low values to reject so that every result is equally likely.
            let threshold = n.wrapping_neg() % n;
            while low < threshold {
                m = u128::from(self.next_u64()) * u128::from(n);
                low = m as u64;
            }
        }
        (m >> 64) as u64
    }

    /// A uniformly distributed `usize` in `0..n` (see [`Rng::below`]).
    ///
    /// # Panics
    /// If `n == 0`.
    #[inline]
    pub fn below_usize(&mut self, n: usize) -> usize {
        self.below(n as u64) as usize
    }

    /// A uniformly distributed `f64` in `[0, 1)` with 53 random bits.
    #[inline]
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// `true` with probability `p` (`p <= 0` never, `p >= 1` always). Always draws one value.
    #[inline]
    pub fn bernoulli(&mut self, p: f64) -> bool {
        self.f64() < p
    }

    /// Shuffles `items` uniformly in place (Fisher-Yates, from the back).
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below_usize(i + 1);
            items.swap(i, j);
        }
    }

    /// Moves a uniformly chosen `k`-subset of `items`, in uniformly random order, to
    /// `items[..k]` (a partial Fisher-Yates shuffle) and returns that prefix.
    ///
    /// # Panics
    /// If `k > items.len()`.
    pub fn choose_prefix<'a, T>(&mut self, items: &'a mut [T], k: usize) -> &'a mut [T] {
        assert!(k <= items.len(), "Rng::choose_prefix: asked for {k} of {} items", items.len());
        let n = items.len();
        for i in 0..k {
            let j = i + self.below_usize(n - i);
            items.swap(i, j);
        }
        &mut items[..k]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_reference_vector() {
        // Published SplitMix64 outputs for seed 0.
        let mut s = 0u64;
        assert_eq!(splitmix64(&mut s), 0xE220_A839_7B1D_CDAF);
        assert_eq!(splitmix64(&mut s), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(splitmix64(&mut s), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn xoshiro_reference_vector() {
        // xoshiro256** from the state {1, 2, 3, 4} (the reference implementation's test state).
        let mut r = Rng { s: [1, 2, 3, 4] };
        let got: Vec<u64> = (0..6).map(|_| r.next_u64()).collect();
        assert_eq!(got, vec![11520, 0, 1509978240, 1215971899390074240, 1216172134540287360, 607988272756665600]);
    }

    #[test]
    fn pinned_stream() {
        // These values pin the whole pipeline (seeding + generator). If this test fails, every
        // data set generated so far has silently changed: do not "fix" the expected values.
        let mut r = Rng::new(42);
        let got: Vec<u64> = (0..4).map(|_| r.next_u64()).collect();
        assert_eq!(got, PINNED_SEED_42);
        let mut r = Rng::new(7);
        let below: Vec<u64> = (0..8).map(|_| r.below(10)).collect();
        assert_eq!(below, PINNED_BELOW_10_SEED_7);
        assert_eq!(derive(1, 2), PINNED_DERIVE_1_2);
        assert_eq!(derive(0, 0), PINNED_DERIVE_0_0);
        let mut r = Rng::new(3);
        let mut v: Vec<u32> = (0..10).collect();
        r.shuffle(&mut v);
        assert_eq!(v, PINNED_SHUFFLE_SEED_3);
        let mut r = Rng::new(5);
        assert_eq!(r.f64().to_bits(), PINNED_F64_SEED_5);
    }

    const PINNED_SEED_42: [u64; 4] =
        [0x1578_0B2E_0C2E_C716, 0x6104_D986_6D11_3A7E, 0xAE17_5332_39E4_99A1, 0xECB8_AD47_03B3_60A1];
    const PINNED_BELOW_10_SEED_7: [u64; 8] = [7, 2, 8, 9, 9, 8, 0, 1];
    const PINNED_DERIVE_1_2: u64 = 0xABC5_60D4_AFA1_C4D5;
    const PINNED_DERIVE_0_0: u64 = 0x5EDA_5B6B_1212_23A4;
    const PINNED_SHUFFLE_SEED_3: [u32; 10] = [9, 4, 8, 0, 7, 2, 3, 1, 5, 6];
    const PINNED_F64_SEED_5: u64 = 0x3FD2_7554_5E32_9532;

    #[test]
    fn same_seed_same_stream_different_seed_different_stream() {
        let a: Vec<u64> = {
            let mut r = Rng::new(123);
            (0..16).map(|_| r.next_u64()).collect()
        };
        let b: Vec<u64> = {
            let mut r = Rng::new(123);
            (0..16).map(|_| r.next_u64()).collect()
        };
        let c: Vec<u64> = {
            let mut r = Rng::new(124);
            (0..16).map(|_| r.next_u64()).collect()
        };
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn derive_is_injective_on_small_ranges() {
        let mut seen = std::collections::HashSet::new();
        for seed in 0..50u64 {
            for stream in 0..50u64 {
                assert!(seen.insert(derive(seed, stream)), "collision at ({seed}, {stream})");
            }
        }
        assert_ne!(derive(0, 1), derive(1, 0));
    }

    #[test]
    fn below_is_in_range_and_roughly_uniform() {
        let mut r = Rng::new(9);
        let mut counts = [0u32; 7];
        for _ in 0..70_000 {
            let x = r.below(7);
            counts[x as usize] += 1;
        }
        for &c in &counts {
            assert!((9_000..11_000).contains(&c), "{counts:?}");
        }
        assert_eq!(r.below(1), 0);
        // A range that is not a power of two and close to 2^64 exercises the rejection branch.
        let big = u64::MAX / 3 * 2;
        for _ in 0..1000 {
            assert!(r.below(big) < big);
        }
        for _ in 0..1000 {
            let _ = r.below(u64::MAX);
        }
    }

    #[test]
    #[should_panic(expected = "empty")]
    fn below_zero_panics() {
        Rng::new(1).below(0);
    }

    #[test]
    fn f64_in_unit_interval() {
        let mut r = Rng::new(11);
        let mut sum = 0.0;
        for _ in 0..10_000 {
            let x = r.f64();
            assert!((0.0..1.0).contains(&x));
            sum += x;
        }
        assert!((sum / 10_000.0 - 0.5).abs() < 0.02);
        assert!(!r.bernoulli(0.0));
        assert!(r.bernoulli(1.0));
    }

    #[test]
    fn shuffle_is_a_permutation_and_uniform_on_three() {
        let mut r = Rng::new(13);
        let mut v: Vec<u32> = (0..100).collect();
        r.shuffle(&mut v);
        let mut sorted = v.clone();
        sorted.sort();
        assert_eq!(sorted, (0..100).collect::<Vec<_>>());
        assert_ne!(v, sorted);
        let mut counts = std::collections::HashMap::new();
        for _ in 0..60_000 {
            let mut w = [0u8, 1, 2];
            r.shuffle(&mut w);
            *counts.entry(w).or_insert(0u32) += 1;
        }
        assert_eq!(counts.len(), 6);
        for &c in counts.values() {
            assert!((9_000..11_000).contains(&c), "{counts:?}");
        }
        let mut empty: [u8; 0] = [];
        r.shuffle(&mut empty);
        let mut one = [5u8];
        r.shuffle(&mut one);
        assert_eq!(one, [5]);
    }

    #[test]
    fn choose_prefix_picks_distinct_items() {
        let mut r = Rng::new(17);
        let mut v: Vec<u32> = (0..20).collect();
        let p = r.choose_prefix(&mut v, 5).to_vec();
        let mut q = p.clone();
        q.sort();
        q.dedup();
        assert_eq!(q.len(), 5);
        assert!(r.choose_prefix(&mut v, 0).is_empty());
        assert_eq!(r.choose_prefix(&mut v, 20).len(), 20);
    }
}
