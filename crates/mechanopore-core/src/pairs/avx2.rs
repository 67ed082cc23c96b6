//! The AVX2 path of [`super::evaluate`]: eight Philox blocks per 256-bit register, four pairs per
//! 256-bit double register, lane by lane the IEEE operations of the scalar reference.

use super::*;
use std::arch::x86_64::*;

const M0: i64 = 0xD251_1F53;
const M1: i64 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// The round keys of the pair stream, round by round, and the words round 1 shares: counter
/// words 2 and 3 are the step's low and high words, the same in every lane, so round 1 differs
/// between lanes only through the identifiers.
struct Keys {
    /// Rounds 2..=10: (k0, k1) of each, splat to every 32-bit lane.
    rounds: [(__m256i, __m256i); 9],
    /// hi(M1 · step_lo) ^ k0 of round 1, splat: round 1's new word 0 is this ^ id_hi.
    one_w0: __m256i,
    /// lo(M1 · step_lo), splat: round 1's new word 1.
    one_w1: __m256i,
    /// step_hi ^ k1 of round 1, splat: round 1's new word 2 is hi(M0 · id_lo) ^ this.
    one_w2: __m256i,
}

/// [`Keys`] of a batch: the key schedule of [`rng::philox4x32_10`] and round 1's shared words.
#[inline(always)]
unsafe fn keys(key: [u32; 2], step: u64) -> Keys {
    let splat = |v: u32| _mm256_set1_epi32(v as i32);
    let (s_lo, s_hi) = (step as u32, (step >> 32) as u32);
    let p = u64::from(s_lo) * (M1 as u64);
    let (k0, k1) = (key[0], key[1]);
    Keys {
        rounds: core::array::from_fn(|r| {
            let r = r as u32 + 1;
            (
                splat(k0.wrapping_add(W0.wrapping_mul(r))),
                splat(k1.wrapping_add(W1.wrapping_mul(r))),
            )
        }),
        one_w0: splat((p >> 32) as u32 ^ k0),
        one_w1: splat(p as u32),
        one_w2: splat(s_hi ^ k1),
    }
}

/// Philox4x32-10 of eight pairs (counter words 0 and 1: the pairs' smaller and larger
/// identifiers, lane l of `lo` and `hi`; words 2 and 3: the step, in `keys`); returns output
/// words 0 and 1, lane l in lane l. The rounds of [`rng::philox4x32_10`], the same integer
/// operations per lane, laid out so that the multiplies need no repacking: each word is kept as
/// two registers of four 64-bit slots, the even lanes' values and the odd lanes' in the low
/// halves (`vpmuludq` reads only those; a product's low half is the low word and its high half
/// the high word, moved down by one shift instead of two shifts and two blends). Only the low
/// halves carry the words; the high halves hold whatever the xors leave there. Round 1 takes its
/// step words from `keys`, the last round computes only words 0 and 1, and each new word is
/// hi ^ (c ^ k), so that only the multiply and one xor wait on the previous round. The even
/// and the odd lanes are two independent chains; two groups of eight at once spilled registers
/// and ran slower (bench/RESULTS.md, 2026-12-23).
#[inline(always)]
unsafe fn philox8(lo: __m256i, hi: __m256i, keys: &Keys) -> (__m256i, __m256i) {
    let (m0, m1) = (_mm256_set1_epi64x(M0), _mm256_set1_epi64x(M1));
    let odd = |v: __m256i| _mm256_srli_epi64::<32>(v);
    let x = |a: __m256i, c: __m256i| _mm256_xor_si256(a, c);
    // round 1, even and odd lanes: [c0, c1, c2, c3]
    let one = |lo: __m256i, hi: __m256i| {
        let p0 = _mm256_mul_epu32(lo, m0);
        [x(hi, keys.one_w0), keys.one_w1, x(odd(p0), keys.one_w2), p0]
    };
    let (mut e, mut o) = (one(lo, hi), one(odd(lo), odd(hi)));
    let round = |[c0, c1, c2, c3]: [__m256i; 4], k0: __m256i, k1: __m256i| {
        let (p0, p1) = (_mm256_mul_epu32(c0, m0), _mm256_mul_epu32(c2, m1));
        [x(odd(p1), x(c1, k0)), p1, x(odd(p0), x(c3, k1)), p0]
    };
    for &(k0, k1) in &keys.rounds[..8] {
        (e, o) = (round(e, k0, k1), round(o, k0, k1));
    }
    // round 10: words 0 and 1 only
    let k0 = keys.rounds[8].0;
    let last = |[_, c1, c2, _]: [__m256i; 4]| {
        let p1 = _mm256_mul_epu32(c2, m1);
        (x(odd(p1), x(c1, k0)), p1)
    };
    let ((w0e, w1e), (w0o, w1o)) = (last(e), last(o));
    // the even lanes' low halves, and the odd lanes' moved up: lane l in lane l
    let pack =
        |e: __m256i, o: __m256i| _mm256_blend_epi32::<0b1010_1010>(e, _mm256_slli_epi64::<32>(o));
    (pack(w0e, w0o), pack(w1e, w1o))
}

/// Philox output words 0 and 1 of lanes `0..n` (and up to the next multiple of 8: garbage
/// that is never read), eight lanes at a time.
///
/// # Safety
/// AVX2; `n <= BATCH`.
#[inline(always)]
unsafe fn all_words(env: &PairEnv, b: &PairBatch, n: usize) -> ([u32; BATCH], [u32; BATCH]) {
    const _: () = assert!(BATCH % 8 == 0);
    let keys = keys(rng::key(env.seed, Stream::Pair), env.step);
    let (mut w0, mut w1) = ([0u32; BATCH], [0u32; BATCH]);
    let ld = |a: &[u32; BATCH], l: usize| _mm256_loadu_si256(a.as_ptr().add(l) as *const __m256i);
    let st = |w: &mut [u32; BATCH], l: usize, v: __m256i| {
        _mm256_storeu_si256(w.as_mut_ptr().add(l) as *mut __m256i, v)
    };
    // l stays a multiple of 8 below n <= BATCH, so l + 8 <= BATCH
    let mut l = 0;
    while l < n {
        let (a0, a1) = philox8(ld(&b.id_lo, l), ld(&b.id_hi, l), &keys);
        st(&mut w0, l, a0);
        st(&mut w1, l, a1);
        l += 8;
    }
    (w0, w1)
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
    let (ws0, ws1) = all_words(env, b, n);
    // SAFETY (loads and stores): l + 8 <= BATCH (l is a multiple of 8 below n <= BATCH).
    let mut l = 0;
    while l < n {
        let w0 = _mm256_loadu_si256(ws0.as_ptr().add(l) as *const __m256i);
        let w1 = _mm256_loadu_si256(ws1.as_ptr().add(l) as *const __m256i);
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
                for k in l..l + 8 {
                    (xi1[k], xi2[k]) = rng::unit_pair(Noise::Gaussian, [ws0[k], ws1[k], 0, 0]);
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

// ---- mixed precision (`mixed.rs`): eight f32 lanes per 256-bit register ----

use super::mixed::{self, In, Lanes, Params};

impl Lanes for __m256 {
    const W: usize = 8;
    #[inline(always)]
    unsafe fn splat(v: f32) -> Self {
        _mm256_set1_ps(v)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32]) -> Self {
        debug_assert!(a.len() >= 8);
        _mm256_loadu_ps(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        _mm256_add_ps(self, o)
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        _mm256_sub_ps(self, o)
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        _mm256_mul_ps(self, o)
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        _mm256_div_ps(self, o)
    }
    #[inline(always)]
    unsafe fn sqrt(self) -> Self {
        _mm256_sqrt_ps(self)
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        _mm256_min_ps(self, o)
    }
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        _mm256_max_ps(self, o)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        _mm256_xor_ps(self, _mm256_set1_ps(-0.0))
    }
    #[inline(always)]
    unsafe fn lt_one(self, o: Self) -> Self {
        _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(self, o), _mm256_set1_ps(1.0))
    }
}

/// `mixed::uniform` on eight words: the odd integer m, converted exactly, times the scale.
#[inline(always)]
unsafe fn uniform_f32(w: __m256i) -> __m256 {
    let m = _mm256_or_si256(_mm256_srli_epi32::<7>(w), _mm256_set1_epi32(1));
    let m = _mm256_sub_epi32(m, _mm256_set1_epi32(1 << 24));
    _mm256_mul_ps(_mm256_cvtepi32_ps(m), _mm256_set1_ps(mixed::UNIFORM_SCALE))
}

/// Lanes l..l+8 of an f64 array, each rounded to f32 (`as f32`: round to nearest).
#[inline(always)]
unsafe fn load_f32(a: &[f64; BATCH], l: usize) -> __m256 {
    let lo = _mm256_cvtpd_ps(_mm256_loadu_pd(a.as_ptr().add(l)));
    let hi = _mm256_cvtpd_ps(_mm256_loadu_pd(a.as_ptr().add(l + 4)));
    _mm256_set_m128(hi, lo)
}

/// Eight f32 lanes into lanes l..l+8 of an f64 array (exact).
#[inline(always)]
unsafe fn store_f64(a: &mut [f64; BATCH], l: usize, v: __m256) {
    let p = a.as_mut_ptr().add(l);
    _mm256_storeu_pd(p, _mm256_cvtps_pd(_mm256_castps256_ps128(v)));
    _mm256_storeu_pd(p.add(4), _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(v)));
}

/// [`super::evaluate`] in mixed precision: noise and kernel eight lanes at a time, whole
/// registers up to the first multiple of 8 at or past `n` (the lanes past `n` are computed and
/// never read).
///
/// # Safety
/// The CPU must have AVX2; `b.n <= BATCH`.
#[target_feature(enable = "avx2")]
pub unsafe fn evaluate_mixed<const T: bool>(env: &PairEnv, b: &PairBatch, o: &mut PairOut) {
    const _: () = assert!(BATCH % 8 == 0);
    let n = b.n;
    let mut xi1 = [0.0f32; BATCH];
    let mut xi2 = [0.0f32; BATCH];
    let (ws0, ws1) = all_words(env, b, n);
    // SAFETY (loads and stores): l + 8 <= BATCH (l is a multiple of 8 below n <= BATCH).
    let mut l = 0;
    while l < n {
        match env.noise {
            Noise::Uniform => {
                let w0 = _mm256_loadu_si256(ws0.as_ptr().add(l) as *const __m256i);
                let w1 = _mm256_loadu_si256(ws1.as_ptr().add(l) as *const __m256i);
                _mm256_storeu_ps(xi1.as_mut_ptr().add(l), uniform_f32(w0));
                _mm256_storeu_ps(xi2.as_mut_ptr().add(l), uniform_f32(w1));
            }
            Noise::Gaussian => {
                for k in l..l + 8 {
                    (xi1[k], xi2[k]) = mixed::unit_pair(Noise::Gaussian, ws0[k], ws1[k]);
                }
            }
        }
        l += 8;
    }
    let mut l = 0;
    while l < n {
        let p = Params::<__m256>::lanes(env.params, b, l);
        let x = In {
            dx: load_f32(&b.dx, l),
            dy: load_f32(&b.dy, l),
            dvx: load_f32(&b.dvx, l),
            dvy: load_f32(&b.dvy, l),
            wbar: load_f32(&b.wbar, l),
            xi1: _mm256_loadu_ps(xi1.as_ptr().add(l)),
            xi2: _mm256_loadu_ps(xi2.as_ptr().add(l)),
        };
        let f = mixed::kernel::<__m256, T>(&p, &x);
        store_f64(&mut o.fx, l, f.fx);
        store_f64(&mut o.fy, l, f.fy);
        store_f64(&mut o.tq, l, f.tq);
        store_f64(&mut o.vir, l, f.vir);
        l += 8;
    }
}
