//! Counter-based random numbers: Philox4x32-10 (Salmon, Moraes, Dror & Shaw, "Parallel random
//! numbers: as easy as 1, 2, 3", SC'11), tested against the Random123 known-answer vectors.
//!
//! The pair noise is a pure function of (seed, stream, step, min id, max id): the same pair gets the
//! same numbers from either side, in any loop order, on any number of threads, after any restart,
//! so a checkpoint needs no generator state. Every stream identifier lives in [`Stream`], the one
//! registry of random streams, so two uses can never collide.

use crate::portable;

const M0: u32 = 0xD251_1F53;
const M1: u32 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// The registry of random streams. The discriminant is the second key word.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Stream {
    /// Particle–particle pair noise; counter = (min id, max id, step lo, step hi).
    Pair = 1,
    /// Particle–wall (imaginary particle) noise; counter = (id, polyline, step lo, step hi).
    Wall = 2,
}

#[inline(always)]
fn mulhilo(a: u32, b: u32) -> (u32, u32) {
    let p = (a as u64) * (b as u64);
    ((p >> 32) as u32, p as u32)
}

/// One Philox4x32-10 block: 10 rounds, key bumped by the Weyl constants between rounds.
#[inline(always)]
pub fn philox4x32_10(ctr: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = ctr;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k[0] = k[0].wrapping_add(W0);
            k[1] = k[1].wrapping_add(W1);
        }
        let (hi0, lo0) = mulhilo(M0, c[0]);
        let (hi1, lo1) = mulhilo(M1, c[2]);
        c = [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0];
    }
    c
}

/// Philox4x32-10 on `L` independent counters at once, laid out lane-wise so that LLVM turns the
/// rounds into SIMD multiplies. Bitwise identical to calling [`philox4x32_10`] per lane.
#[inline(always)]
pub fn philox4x32_10_lanes<const L: usize>(ctr: &mut [[u32; L]; 4], key: [u32; 2]) {
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k[0] = k[0].wrapping_add(W0);
            k[1] = k[1].wrapping_add(W1);
        }
        for l in 0..L {
            let (hi0, lo0) = mulhilo(M0, ctr[0][l]);
            let (hi1, lo1) = mulhilo(M1, ctr[2][l]);
            let c1 = ctr[1][l];
            let c3 = ctr[3][l];
            ctr[0][l] = hi1 ^ c1 ^ k[0];
            ctr[1][l] = lo1;
            ctr[2][l] = hi0 ^ c3 ^ k[1];
            ctr[3][l] = lo0;
        }
    }
}

/// The distribution of the unit-variance pair noise ξ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Noise {
    /// Uniform on [−√3, √3) (variance 1), as Groot & Warren and HOOMD-blue use; one 32-bit word
    /// per number, no transcendental functions.
    Uniform,
    /// Standard normal by Box–Muller from two 32-bit words, with the logarithm and sine/cosine
    /// of `portable.rs` (the same bits on every platform).
    Gaussian,
}

const TWO_POW_M32: f64 = 1.0 / 4_294_967_296.0;
const SQRT12: f64 = 3.464_101_615_137_754_6;

/// A 32-bit word to a uniform number in (0, 1): never exactly 0 or 1.
#[inline(always)]
pub fn to_open_unit(x: u32) -> f64 {
    (x as f64 + 0.5) * TWO_POW_M32
}

/// Two unit-variance, zero-mean numbers from one Philox block.
#[inline(always)]
pub fn unit_pair(noise: Noise, w: [u32; 4]) -> (f64, f64) {
    match noise {
        Noise::Uniform => (
            (to_open_unit(w[0]) - 0.5) * SQRT12,
            (to_open_unit(w[1]) - 0.5) * SQRT12,
        ),
        Noise::Gaussian => {
            // Box–Muller with the portable logarithm and sine/cosine (`portable.rs`), not the
            // platform's libm, so that the bits are the same on every machine
            let r = (-2.0 * portable::ln(to_open_unit(w[0]))).sqrt();
            let (s, c) = portable::sin_cos_turns(to_open_unit(w[1]));
            (r * c, r * s)
        }
    }
}

/// The counter of the pair noise for particles `id_a`, `id_b` (any order) at `step`.
#[inline(always)]
pub fn pair_counter(id_a: u32, id_b: u32, step: u64) -> [u32; 4] {
    [
        id_a.min(id_b),
        id_a.max(id_b),
        step as u32,
        (step >> 32) as u32,
    ]
}

/// The counter of the wall noise for particle `id` and polyline `polyline` at `step`.
#[inline(always)]
pub fn wall_counter(id: u32, polyline: u32, step: u64) -> [u32; 4] {
    [id, polyline, step as u32, (step >> 32) as u32]
}

/// The key of a stream for a run seed.
#[inline(always)]
pub fn key(seed: u32, stream: Stream) -> [u32; 2] {
    [seed, stream as u32]
}

/// The two unit-variance numbers (ξ1, ξ2) of pair (a, b) at `step`; symmetric in a and b.
pub fn pair_noise(seed: u32, noise: Noise, step: u64, id_a: u32, id_b: u32) -> (f64, f64) {
    unit_pair(
        noise,
        philox4x32_10(pair_counter(id_a, id_b, step), key(seed, Stream::Pair)),
    )
}

/// The two unit-variance numbers (ξ1, ξ2) of particle `id` and the imaginary particle of
/// polyline `polyline` at `step`.
#[inline(always)]
pub fn wall_noise(seed: u32, noise: Noise, step: u64, id: u32, polyline: u32) -> (f64, f64) {
    unit_pair(
        noise,
        philox4x32_10(wall_counter(id, polyline, step), key(seed, Stream::Wall)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random123's published known-answer vectors for philox4x32 with 10 rounds.
    #[test]
    fn philox_known_answers() {
        assert_eq!(
            philox4x32_10([0; 4], [0; 2]),
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0]
            ),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    #[test]
    fn lanes_match_scalar() {
        let mut ctr = [[0u32; 8]; 4];
        for l in 0..8 {
            ctr[0][l] = l as u32 * 7919;
            ctr[1][l] = 100 + l as u32;
            ctr[2][l] = 0xdead_0000 ^ l as u32;
            ctr[3][l] = 3;
        }
        let expected: Vec<[u32; 4]> = (0..8)
            .map(|l| philox4x32_10([ctr[0][l], ctr[1][l], ctr[2][l], ctr[3][l]], [11, 2]))
            .collect();
        philox4x32_10_lanes(&mut ctr, [11, 2]);
        for (l, e) in expected.iter().enumerate() {
            assert_eq!([ctr[0][l], ctr[1][l], ctr[2][l], ctr[3][l]], *e);
        }
    }

    #[test]
    fn pair_noise_is_symmetric_and_step_dependent() {
        for noise in [Noise::Uniform, Noise::Gaussian] {
            assert_eq!(
                pair_noise(5, noise, 10, 3, 9),
                pair_noise(5, noise, 10, 9, 3)
            );
            assert_ne!(
                pair_noise(5, noise, 10, 3, 9),
                pair_noise(5, noise, 11, 3, 9)
            );
            assert_ne!(
                pair_noise(5, noise, 10, 3, 9),
                pair_noise(6, noise, 10, 3, 9)
            );
        }
    }

    /// The wall stream is its own: a particle and a polyline with the numbers of a pair get
    /// other noise than that pair.
    #[test]
    fn wall_noise_is_its_own_stream() {
        for noise in [Noise::Uniform, Noise::Gaussian] {
            assert_ne!(
                wall_noise(5, noise, 10, 3, 9),
                pair_noise(5, noise, 10, 3, 9)
            );
            assert_ne!(
                wall_noise(5, noise, 10, 3, 9),
                wall_noise(5, noise, 10, 9, 3)
            );
            assert_ne!(
                wall_noise(5, noise, 10, 3, 1),
                wall_noise(5, noise, 11, 3, 1)
            );
        }
    }

    /// Both distributions have zero mean, unit variance and uncorrelated components (1 %).
    #[test]
    fn unit_variance() {
        for noise in [Noise::Uniform, Noise::Gaussian] {
            let n = 400_000u32;
            let (mut s1, mut s2, mut q1, mut q2, mut c) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for k in 0..n {
                let (a, b) = pair_noise(1, noise, k as u64, 0, 1);
                s1 += a;
                s2 += b;
                q1 += a * a;
                q2 += b * b;
                c += a * b;
            }
            let nf = n as f64;
            assert!((s1 / nf).abs() < 0.01 && (s2 / nf).abs() < 0.01);
            assert!((q1 / nf - 1.0).abs() < 0.01, "{noise:?} var1 {}", q1 / nf);
            assert!((q2 / nf - 1.0).abs() < 0.01, "{noise:?} var2 {}", q2 / nf);
            assert!((c / nf).abs() < 0.01);
        }
    }
}
