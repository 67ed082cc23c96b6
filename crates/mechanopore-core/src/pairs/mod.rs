//! Batched evaluation of the FDPD pair kernel: the noise (Philox4x32-10) and the forces of up to
//! [`BATCH`] pairs at once, with an AVX2 path (eight Philox blocks per 256-bit register, four pairs
//! per 256-bit double register) and a scalar path.
//!
//! The two paths are bitwise identical: the AVX2 path performs, lane by lane, exactly the IEEE
//! operations of [`fdpd_pair`] and [`unit_pair`] in the same order (no fused multiply–add, no
//! approximate reciprocal or square root), so the machine a run happens on never changes its
//! trajectory. The test `avx2_equals_scalar` checks this on random batches.

use crate::forces::{fdpd_pair, PairParams};
use crate::rng::{self, Noise, Stream};

/// Pairs evaluated per call.
pub const BATCH: usize = 64;

/// The input of one batch, structure-of-arrays; lanes `n..BATCH` are ignored.
#[derive(Clone)]
pub struct PairBatch {
    pub n: usize,
    /// The smaller and the larger identifier of the pair (the Philox counter words 0 and 1).
    pub id_lo: [u32; BATCH],
    pub id_hi: [u32; BATCH],
    /// Index of the pair's kind pair in the parameter table.
    pub kp: [u32; BATCH],
    pub dx: [f64; BATCH],
    pub dy: [f64; BATCH],
    pub r2: [f64; BATCH],
    pub dvx: [f64; BATCH],
    pub dvy: [f64; BATCH],
    pub wbar: [f64; BATCH],
}

impl Default for PairBatch {
    fn default() -> Self {
        PairBatch {
            n: 0,
            id_lo: [0; BATCH],
            id_hi: [0; BATCH],
            kp: [0; BATCH],
            dx: [0.0; BATCH],
            dy: [0.0; BATCH],
            r2: [0.0; BATCH],
            dvx: [0.0; BATCH],
            dvy: [0.0; BATCH],
            wbar: [0.0; BATCH],
        }
    }
}

/// Force on the first particle (minus on the second), torque on both, r·F^C, per lane.
#[derive(Clone)]
pub struct PairOut {
    pub fx: [f64; BATCH],
    pub fy: [f64; BATCH],
    pub tq: [f64; BATCH],
    pub vir: [f64; BATCH],
}

impl Default for PairOut {
    fn default() -> Self {
        PairOut {
            fx: [0.0; BATCH],
            fy: [0.0; BATCH],
            tq: [0.0; BATCH],
            vir: [0.0; BATCH],
        }
    }
}

/// What a batch needs besides its lanes.
#[derive(Clone, Copy)]
pub struct PairEnv<'a> {
    pub params: &'a [PairParams],
    pub seed: u32,
    pub step: u64,
    pub noise: Noise,
}

/// Whether the AVX2 path can run here (checked once; the answer never changes).
pub fn have_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::OnceLock;
        static HAVE: OnceLock<bool> = OnceLock::new();
        *HAVE.get_or_init(|| std::arch::is_x86_feature_detected!("avx2"))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Evaluates lanes `0..b.n` into `o`. Pairs whose kind pair has a cutoff below √r2 (masked
/// kinds) give exact zeros. `T` = transverse terms on (full FDPD). `simd` asks for the AVX2 path
/// (taken only where the CPU has AVX2); both paths give the same bits.
#[inline]
pub fn evaluate<const T: bool>(env: &PairEnv, b: &PairBatch, o: &mut PairOut, simd: bool) {
    #[cfg(target_arch = "x86_64")]
    if simd && have_avx2() {
        // SAFETY: the CPU has AVX2 (checked just above); the function reads and writes only
        // inside the fixed-size arrays of `b` and `o` (see the comments there).
        unsafe { avx2::evaluate::<T>(env, b, o) };
        return;
    }
    let _ = simd;
    evaluate_scalar::<T>(env, b, o, 0, b.n);
}

/// One lane, the reference definition: Philox block, unit-variance pair, clamped kernel, mask.
#[inline(always)]
fn lane<const T: bool>(env: &PairEnv, b: &PairBatch, o: &mut PairOut, l: usize, xi: (f64, f64)) {
    let p = &env.params[b.kp[l] as usize];
    let r2 = b.r2[l];
    // pairs of kinds with a shorter cutoff than the grid's are masked out, branch-free
    let inside = if r2 < p.r_cut * p.r_cut { 1.0 } else { 0.0 };
    // masked lanes stay finite (the mask multiplies, so inf or NaN must not appear)
    let r = r2.sqrt().clamp(1e-9, p.r_cut.max(1e-9));
    let pf = fdpd_pair::<T>(
        p, b.dx[l], b.dy[l], r, b.dvx[l], b.dvy[l], b.wbar[l], xi.0, xi.1, 1.0,
    );
    o.fx[l] = pf.fx * inside;
    o.fy[l] = pf.fy * inside;
    o.tq[l] = pf.torque * inside;
    o.vir[l] = pf.virial * inside;
}

#[inline(always)]
fn lane_noise(env: &PairEnv, b: &PairBatch, l: usize) -> (f64, f64) {
    let ctr = [
        b.id_lo[l],
        b.id_hi[l],
        env.step as u32,
        (env.step >> 32) as u32,
    ];
    rng::unit_pair(
        env.noise,
        rng::philox4x32_10(ctr, rng::key(env.seed, Stream::Pair)),
    )
}

fn evaluate_scalar<const T: bool>(
    env: &PairEnv,
    b: &PairBatch,
    o: &mut PairOut,
    l0: usize,
    l1: usize,
) {
    for l in l0..l1 {
        let xi = lane_noise(env, b, l);
        lane::<T>(env, b, o, l, xi);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2;

#[cfg(test)]
mod tests {
    use super::*;

    fn random_batch(seed: u64, nk: usize) -> PairBatch {
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut b = PairBatch {
            n: 61,
            ..Default::default()
        };
        for l in 0..BATCH {
            let (dx, dy) = (2.4 * rnd() - 1.2, 2.4 * rnd() - 1.2);
            b.dx[l] = dx;
            b.dy[l] = dy;
            b.r2[l] = dx * dx + dy * dy;
            b.dvx[l] = rnd() - 0.5;
            b.dvy[l] = rnd() - 0.5;
            b.wbar[l] = 4.0 * rnd() - 2.0;
            let a = (rnd() * 4e9) as u32;
            let c = (rnd() * 4e9) as u32;
            b.id_lo[l] = a.min(c);
            b.id_hi[l] = a.max(c);
            b.kp[l] = if l < 40 {
                0
            } else {
                (rnd() * nk as f64) as u32
            };
        }
        b
    }

    /// The AVX2 path is bitwise the scalar path (noise, kernel, masking), both noises.
    #[test]
    fn avx2_equals_scalar() {
        if !have_avx2() {
            return;
        }
        let params = [
            PairParams::new(50.0, 45.0, 45.0, 1.0, 0.1, 0.005),
            PairParams::new(25.0, 4.5, 0.0, 1.2, 0.1, 0.01),
            PairParams::new(50.0, 45.0, 45.0, 0.0, 0.1, 0.005),
        ];
        for noise in [Noise::Uniform, Noise::Gaussian] {
            for seed in 0..20u64 {
                let b = random_batch(seed, 3);
                let env = PairEnv {
                    params: &params,
                    seed: seed as u32 * 77,
                    step: seed * 0x1_0000_0003,
                    noise,
                };
                let (mut a, mut c) = (PairOut::default(), PairOut::default());
                evaluate::<true>(&env, &b, &mut a, true);
                evaluate::<true>(&env, &b, &mut c, false);
                for l in 0..b.n {
                    assert_eq!(a.fx[l].to_bits(), c.fx[l].to_bits(), "fx lane {l}");
                    assert_eq!(a.fy[l].to_bits(), c.fy[l].to_bits(), "fy lane {l}");
                    assert_eq!(a.tq[l].to_bits(), c.tq[l].to_bits(), "tq lane {l}");
                    assert_eq!(a.vir[l].to_bits(), c.vir[l].to_bits(), "vir lane {l}");
                }
                evaluate::<false>(&env, &b, &mut a, true);
                evaluate::<false>(&env, &b, &mut c, false);
                for l in 0..b.n {
                    assert_eq!(a.fx[l].to_bits(), c.fx[l].to_bits(), "fx lane {l}");
                    assert_eq!(a.fy[l].to_bits(), c.fy[l].to_bits(), "fy lane {l}");
                    assert_eq!(a.vir[l].to_bits(), c.vir[l].to_bits(), "vir lane {l}");
                }
            }
        }
    }
}
