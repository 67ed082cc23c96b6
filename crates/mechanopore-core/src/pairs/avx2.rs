//! The AVX2 path of [`super::evaluate`]: eight Philox blocks per 256-bit register, four pairs per
//! 256-bit double register, lane by lane the IEEE operations of the scalar reference.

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
