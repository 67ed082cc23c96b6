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
mod avx2 {
    use super::*;
    use std::arch::x86_64::*;

    const M0: i64 = 0xD251_1F53;
    const M1: i64 = 0xCD9E_8D57;
    const W0: u32 = 0x9E37_79B9;
    const W1: u32 = 0xBB67_AE85;

    /// 32×32 → 64 products of the eight u32 lanes of `c` with `m`, split into the high and low
    /// words, each back in its own lane.
    #[inline(always)]
    unsafe fn mulhilo8(c: __m256i, m: __m256i) -> (__m256i, __m256i) {
        let pe = _mm256_mul_epu32(c, m); // lanes 0, 2, 4, 6 (64-bit products)
        let po = _mm256_mul_epu32(_mm256_srli_epi64::<32>(c), m); // lanes 1, 3, 5, 7
        let hi = _mm256_blend_epi32::<0b1010_1010>(_mm256_srli_epi64::<32>(pe), po);
        let lo = _mm256_blend_epi32::<0b1010_1010>(pe, _mm256_slli_epi64::<32>(po));
        (hi, lo)
    }

    /// Philox4x32-10 on eight counters (word k of lane l in `c[k]` lane l); returns output
    /// words 0 and 1 (the pair noise uses only those).
    #[inline(always)]
    unsafe fn philox8(c: [__m256i; 4], key: [u32; 2]) -> (__m256i, __m256i) {
        let (m0, m1) = (_mm256_set1_epi64x(M0), _mm256_set1_epi64x(M1));
        let [mut c0, mut c1, mut c2, mut c3] = c;
        let (mut k0, mut k1) = (key[0], key[1]);
        for round in 0..10 {
            if round > 0 {
                k0 = k0.wrapping_add(W0);
                k1 = k1.wrapping_add(W1);
            }
            let (hi0, lo0) = mulhilo8(c0, m0);
            let (hi1, lo1) = mulhilo8(c2, m1);
            let n0 = _mm256_xor_si256(_mm256_xor_si256(hi1, c1), _mm256_set1_epi32(k0 as i32));
            let n2 = _mm256_xor_si256(_mm256_xor_si256(hi0, c3), _mm256_set1_epi32(k1 as i32));
            c0 = n0;
            c1 = lo1;
            c2 = n2;
            c3 = lo0;
        }
        (c0, c1)
    }

    /// u32 lanes 0..4 of `x` as exact doubles.
    #[inline(always)]
    unsafe fn u32_to_f64(x: __m128i) -> __m256d {
        let flipped = _mm_xor_si128(x, _mm_set1_epi32(i32::MIN));
        _mm256_add_pd(_mm256_cvtepi32_pd(flipped), _mm256_set1_pd(2_147_483_648.0))
    }

    /// `unit_pair` Uniform: ((x + 0.5) 2⁻³² − 0.5) √12, the same operations per lane.
    #[inline(always)]
    unsafe fn uniform(x: __m128i) -> __m256d {
        let v = _mm256_add_pd(u32_to_f64(x), _mm256_set1_pd(0.5));
        let v = _mm256_mul_pd(v, _mm256_set1_pd(1.0 / 4_294_967_296.0));
        let v = _mm256_sub_pd(v, _mm256_set1_pd(0.5));
        _mm256_mul_pd(v, _mm256_set1_pd(3.464_101_615_137_754_6))
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn evaluate<const T: bool>(env: &PairEnv, b: &PairBatch, o: &mut PairOut) {
        let n = b.n;
        let mut xi1 = [0.0f64; BATCH];
        let mut xi2 = [0.0f64; BATCH];
        // noise, eight lanes at a time (lanes past n compute garbage that is never read)
        let key = rng::key(env.seed, Stream::Pair);
        let s_lo = _mm256_set1_epi32(env.step as u32 as i32);
        let s_hi = _mm256_set1_epi32((env.step >> 32) as u32 as i32);
        let mut l = 0;
        while l < n {
            // SAFETY (loads/stores): l + 8 <= BATCH because BATCH is a multiple of 8.
            let lo = _mm256_loadu_si256(b.id_lo.as_ptr().add(l) as *const __m256i);
            let hi = _mm256_loadu_si256(b.id_hi.as_ptr().add(l) as *const __m256i);
            let (w0, w1) = philox8([lo, hi, s_lo, s_hi], key);
            match env.noise {
                Noise::Uniform => {
                    let p1 = xi1.as_mut_ptr().add(l);
                    let p2 = xi2.as_mut_ptr().add(l);
                    _mm256_storeu_pd(p1, uniform(_mm256_castsi256_si128(w0)));
                    _mm256_storeu_pd(p1.add(4), uniform(_mm256_extracti128_si256::<1>(w0)));
                    _mm256_storeu_pd(p2, uniform(_mm256_castsi256_si128(w1)));
                    _mm256_storeu_pd(p2.add(4), uniform(_mm256_extracti128_si256::<1>(w1)));
                }
                Noise::Gaussian => {
                    let mut a = [0u32; 8];
                    let mut c = [0u32; 8];
                    _mm256_storeu_si256(a.as_mut_ptr() as *mut __m256i, w0);
                    _mm256_storeu_si256(c.as_mut_ptr() as *mut __m256i, w1);
                    for k in 0..8 {
                        let (u, v) = rng::unit_pair(Noise::Gaussian, [a[k], c[k], 0, 0]);
                        xi1[l + k] = u;
                        xi2[l + k] = v;
                    }
                }
            }
            l += 8;
        }
        // kernel, four lanes at a time when they share a kind pair, else lane by lane
        let mut l = 0;
        while l + 4 <= n {
            let k = b.kp[l];
            if b.kp[l + 1] == k && b.kp[l + 2] == k && b.kp[l + 3] == k {
                kernel4::<T>(&env.params[k as usize], b, o, &xi1, &xi2, l);
            } else {
                for q in l..l + 4 {
                    lane::<T>(env, b, o, q, (xi1[q], xi2[q]));
                }
            }
            l += 4;
        }
        for q in l..n {
            lane::<T>(env, b, o, q, (xi1[q], xi2[q]));
        }
    }

    /// `lane` for four lanes l..l+4 that share the parameters `p`; each operation is the one
    /// `fdpd_pair` performs, in the same order.
    #[inline(always)]
    unsafe fn kernel4<const T: bool>(
        p: &PairParams,
        b: &PairBatch,
        o: &mut PairOut,
        xi1: &[f64; BATCH],
        xi2: &[f64; BATCH],
        l: usize,
    ) {
        // SAFETY: l + 4 <= n <= BATCH for every load and store below.
        let ld = |a: &[f64; BATCH]| _mm256_loadu_pd(a.as_ptr().add(l));
        let set = |v: f64| _mm256_set1_pd(v);
        let (mul, add, sub) = (_mm256_mul_pd, _mm256_add_pd, _mm256_sub_pd);
        let (dx, dy, r2) = (ld(&b.dx), ld(&b.dy), ld(&b.r2));
        let (dvx, dvy) = (ld(&b.dvx), ld(&b.dvy));
        let rc2 = p.r_cut * p.r_cut;
        let inside = _mm256_and_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, set(rc2)), set(1.0));
        let r = _mm256_max_pd(
            set(1e-9),
            _mm256_min_pd(_mm256_sqrt_pd(r2), set(p.r_cut.max(1e-9))),
        );
        let inv_r = _mm256_div_pd(set(1.0), r);
        let ex = mul(dx, inv_r);
        let ey = mul(dy, inv_r);
        let g = sub(set(1.0), mul(r, set(p.inv_r_cut)));
        let g2 = mul(g, g);
        let fc = mul(set(1.0 * p.a), g);
        let eu = add(mul(ex, dvx), mul(ey, dvy));
        let central = add(
            sub(fc, mul(mul(g2, set(p.gamma_par)), eu)),
            mul(mul(g, set(p.sigma_par_dt)), ld(xi1)),
        );
        let mut fx = mul(central, ex);
        let mut fy = mul(central, ey);
        let zero = _mm256_setzero_pd();
        let mut torque = zero;
        if T {
            let wbar = ld(&b.wbar);
            let ux = add(dvx, mul(wbar, dy));
            let uy = sub(dvy, mul(wbar, dx));
            let upx = sub(ux, mul(eu, ex));
            let upy = sub(uy, mul(eu, ey));
            let s = mul(mul(g, set(p.sigma_perp_dt)), ld(xi2));
            let ng2 = _mm256_xor_pd(g2, set(-0.0));
            let ng2g = mul(ng2, set(p.gamma_perp));
            let tx = sub(mul(ng2g, upx), mul(s, ey));
            let ty = add(mul(ng2g, upy), mul(s, ex));
            fx = add(fx, tx);
            fy = add(fy, ty);
            torque = mul(set(-0.5), sub(mul(dx, ty), mul(dy, tx)));
        }
        let vir = mul(r, fc);
        _mm256_storeu_pd(o.fx.as_mut_ptr().add(l), mul(fx, inside));
        _mm256_storeu_pd(o.fy.as_mut_ptr().add(l), mul(fy, inside));
        _mm256_storeu_pd(o.tq.as_mut_ptr().add(l), mul(torque, inside));
        _mm256_storeu_pd(o.vir.as_mut_ptr().add(l), mul(vir, inside));
    }
}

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
