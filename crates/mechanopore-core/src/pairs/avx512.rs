//! The AVX-512 path of [`super::evaluate`] (AVX-512F only): sixteen Philox blocks per 512-bit
//! register, eight pairs per 512-bit double register, lane by lane the IEEE operations of the
//! scalar reference ([`super::lane`], [`crate::forces::fdpd_pair`], [`crate::rng::unit_pair`])
//! in the same order: no fused multiply–add, no `rcp14`/`rsqrt14` estimates (`div` and `sqrt`
//! are correctly rounded), the masks applied by multiplying with 1.0 or 0.0 as the scalar path
//! does (a zero-masking move would give +0.0 where the product gives −0.0).
//!
//! Unlike the AVX2 path, groups of eight lanes with different kind pairs stay vectorised: their
//! parameters are gathered lane by lane into registers (the same values the scalar path reads).

use super::*;
use std::arch::x86_64::*;

const M0: i64 = 0xD251_1F53;
const M1: i64 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;
/// `_MM_PERM_CDAB`: swaps the two u32 words of every 64-bit lane.
const SWAP: _MM_PERM_ENUM = 0b10_11_00_01;

/// 32×32 → 64 products of the sixteen u32 lanes of `c` with `m` (the multiplier in the low word
/// of each 64-bit lane), split into the high and the low words, each back in its own lane.
#[inline(always)]
unsafe fn mulhilo16(c: __m512i, m: __m512i) -> (__m512i, __m512i) {
    // the 64-bit products of words 0, 2, 4, … (pe) and of words 1, 3, 5, … (po), low word first
    let pe = _mm512_mul_epu32(c, m);
    let po = _mm512_mul_epu32(_mm512_shuffle_epi32::<SWAP>(c), m);
    // even words take the high word of pe (swapped down), odd ones keep po's high word
    let hi = _mm512_mask_shuffle_epi32::<SWAP>(po, 0x5555, pe);
    // odd words take the low word of po (swapped up), even ones keep pe's low word
    let lo = _mm512_mask_shuffle_epi32::<SWAP>(pe, 0xAAAA, po);
    (hi, lo)
}

/// Philox4x32-10 on `K` × sixteen counters (word k of lane l of chain q in `c[q][k]` lane l);
/// returns output words 0 and 1 of each chain (the pair noise uses only those). `keys[r]` is the
/// round key of round r. The `K` independent chains are interleaved round by round, so that one
/// chain's multiplies fill the latency of another's.
#[inline(always)]
unsafe fn philox16<const K: usize>(
    c: [[__m512i; 4]; K],
    keys: &[(__m512i, __m512i); 10],
) -> [(__m512i, __m512i); K] {
    let (m0, m1) = (_mm512_set1_epi64(M0), _mm512_set1_epi64(M1));
    let mut c = c;
    for &(k0, k1) in keys {
        for q in 0..K {
            let [c0, c1, c2, c3] = c[q];
            let (hi0, lo0) = mulhilo16(c0, m0);
            let (hi1, lo1) = mulhilo16(c2, m1);
            // 0x96: a ^ b ^ c
            let n0 = _mm512_ternarylogic_epi32::<0x96>(hi1, c1, k0);
            let n2 = _mm512_ternarylogic_epi32::<0x96>(hi0, c3, k1);
            c[q] = [n0, lo1, n2, lo0];
        }
    }
    c.map(|[c0, c1, _, _]| (c0, c1))
}

/// Philox output words 0 and 1 of lanes `l..l + 16 K`, `K` chains of sixteen.
#[inline(always)]
unsafe fn words<const K: usize>(
    b: &PairBatch,
    keys: &[(__m512i, __m512i); 10],
    s_lo: __m512i,
    s_hi: __m512i,
    l: usize,
) -> [(__m512i, __m512i); K] {
    // SAFETY (loads): l + 16 K <= BATCH (see the callers' loops).
    let ctr: [[__m512i; 4]; K] = core::array::from_fn(|q| {
        let lo = _mm512_loadu_si512(b.id_lo.as_ptr().add(l + 16 * q) as *const _);
        let hi = _mm512_loadu_si512(b.id_hi.as_ptr().add(l + 16 * q) as *const _);
        [lo, hi, s_lo, s_hi]
    });
    philox16::<K>(ctr, keys)
}

/// The noise of lanes `l..l + 16 K` into `xi1`, `xi2`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn noise<const K: usize>(
    env: &PairEnv,
    b: &PairBatch,
    keys: &[(__m512i, __m512i); 10],
    s_lo: __m512i,
    s_hi: __m512i,
    xi1: &mut [f64; BATCH],
    xi2: &mut [f64; BATCH],
    l: usize,
) {
    let w = words::<K>(b, keys, s_lo, s_hi, l);
    for (q, &(w0, w1)) in w.iter().enumerate() {
        let l = l + 16 * q;
        match env.noise {
            Noise::Uniform => {
                let p1 = xi1.as_mut_ptr().add(l);
                let p2 = xi2.as_mut_ptr().add(l);
                _mm512_storeu_pd(p1, uniform(_mm512_castsi512_si256(w0)));
                _mm512_storeu_pd(p1.add(8), uniform(_mm512_extracti64x4_epi64::<1>(w0)));
                _mm512_storeu_pd(p2, uniform(_mm512_castsi512_si256(w1)));
                _mm512_storeu_pd(p2.add(8), uniform(_mm512_extracti64x4_epi64::<1>(w1)));
            }
            Noise::Gaussian => {
                // Box–Muller (`portable.rs`'s ln and sin_cos) stays scalar, as in every path
                let mut a = [0u32; 16];
                let mut c = [0u32; 16];
                _mm512_storeu_si512(a.as_mut_ptr() as *mut _, w0);
                _mm512_storeu_si512(c.as_mut_ptr() as *mut _, w1);
                for k in 0..16 {
                    let (u, v) = rng::unit_pair(Noise::Gaussian, [a[k], c[k], 0, 0]);
                    xi1[l + k] = u;
                    xi2[l + k] = v;
                }
            }
        }
    }
}

/// `unit_pair` Uniform on eight u32 words: ((x + 0.5) 2⁻³² − 0.5) √12, the same operations per
/// lane (the u32 → f64 conversion is exact, as `x as f64` is).
#[inline(always)]
unsafe fn uniform(x: __m256i) -> __m512d {
    let v = _mm512_add_pd(_mm512_cvtepu32_pd(x), _mm512_set1_pd(0.5));
    let v = _mm512_mul_pd(v, _mm512_set1_pd(1.0 / 4_294_967_296.0));
    let v = _mm512_sub_pd(v, _mm512_set1_pd(0.5));
    _mm512_mul_pd(v, _mm512_set1_pd(3.464_101_615_137_754_6))
}

/// The parameters of eight lanes, each value computed from the lane's [`PairParams`] with the
/// scalar expression of [`super::lane`] and [`fdpd_pair`].
struct Params8 {
    /// `1.0 * a` (`conservative * p.a`, conservative = 1)
    a: __m512d,
    gamma_par: __m512d,
    gamma_perp: __m512d,
    sigma_par_dt: __m512d,
    sigma_perp_dt: __m512d,
    inv_r_cut: __m512d,
    /// `r_cut * r_cut`
    rc2: __m512d,
    /// `r_cut.max(1e-9)`
    r_hi: __m512d,
}

impl Params8 {
    #[inline(always)]
    unsafe fn splat(p: &PairParams) -> Self {
        let set = |v: f64| _mm512_set1_pd(v);
        Params8 {
            a: set(1.0 * p.a),
            gamma_par: set(p.gamma_par),
            gamma_perp: set(p.gamma_perp),
            sigma_par_dt: set(p.sigma_par_dt),
            sigma_perp_dt: set(p.sigma_perp_dt),
            inv_r_cut: set(p.inv_r_cut),
            rc2: set(p.r_cut * p.r_cut),
            r_hi: set(p.r_cut.max(1e-9)),
        }
    }

    /// Lanes l..l+8 with their own kind pairs (indexing `params` as the scalar path does).
    #[inline(always)]
    unsafe fn gather(params: &[PairParams], kp: &[u32; BATCH], l: usize) -> Self {
        let mut f = [[0.0f64; 8]; 8];
        for q in 0..8 {
            let p = &params[kp[l + q] as usize];
            f[0][q] = 1.0 * p.a;
            f[1][q] = p.gamma_par;
            f[2][q] = p.gamma_perp;
            f[3][q] = p.sigma_par_dt;
            f[4][q] = p.sigma_perp_dt;
            f[5][q] = p.inv_r_cut;
            f[6][q] = p.r_cut * p.r_cut;
            f[7][q] = p.r_cut.max(1e-9);
        }
        // SAFETY: each row holds exactly eight doubles.
        let ld = |k: usize| _mm512_loadu_pd(f[k].as_ptr());
        Params8 {
            a: ld(0),
            gamma_par: ld(1),
            gamma_perp: ld(2),
            sigma_par_dt: ld(3),
            sigma_perp_dt: ld(4),
            inv_r_cut: ld(5),
            rc2: ld(6),
            r_hi: ld(7),
        }
    }
}

/// The round keys of the pair stream (broadcast once per batch) and the step's counter words.
#[inline(always)]
unsafe fn round_keys(env: &PairEnv) -> ([(__m512i, __m512i); 10], __m512i, __m512i) {
    let mut keys = [(_mm512_setzero_si512(), _mm512_setzero_si512()); 10];
    let [mut k0, mut k1] = rng::key(env.seed, Stream::Pair);
    for (round, k) in keys.iter_mut().enumerate() {
        if round > 0 {
            k0 = k0.wrapping_add(W0);
            k1 = k1.wrapping_add(W1);
        }
        *k = (_mm512_set1_epi32(k0 as i32), _mm512_set1_epi32(k1 as i32));
    }
    let s_lo = _mm512_set1_epi32(env.step as u32 as i32);
    let s_hi = _mm512_set1_epi32((env.step >> 32) as u32 as i32);
    (keys, s_lo, s_hi)
}

/// # Safety
/// The CPU must have AVX-512F. Reads and writes stay inside the fixed-size arrays of `b` and
/// `o` (lanes `0..b.n`, `b.n <= BATCH`) and the local noise arrays.
#[target_feature(enable = "avx512f")]
pub unsafe fn evaluate<const T: bool>(env: &PairEnv, b: &PairBatch, o: &mut PairOut) {
    let n = b.n;
    debug_assert!(n <= BATCH);
    let mut xi1 = [0.0f64; BATCH];
    let mut xi2 = [0.0f64; BATCH];
    let (keys, s_lo, s_hi) = round_keys(env);
    // noise, 64 lanes at a time in four interleaved chains while more than 48 are left, then
    // 32 in two while more than 16 are, then 16 (lanes past n compute garbage that is never
    // read). l stays a multiple of 16, so with BATCH a multiple of 16: four chains run only at
    // l < n - 48 <= BATCH - 48, hence l + 64 <= BATCH; two at l < n - 16, hence
    // l + 32 <= BATCH; one chain at l < n, hence l + 16 <= BATCH. Four chains hide the
    // multiplies' latency better than two (eight spill: `evaluate_mixed`).
    const _: () = assert!(BATCH % 16 == 0);
    let mut l = 0;
    while l < n {
        if n - l > 48 {
            noise::<4>(env, b, &keys, s_lo, s_hi, &mut xi1, &mut xi2, l);
            l += 64;
        } else if n - l > 16 {
            noise::<2>(env, b, &keys, s_lo, s_hi, &mut xi1, &mut xi2, l);
            l += 32;
        } else {
            noise::<1>(env, b, &keys, s_lo, s_hi, &mut xi1, &mut xi2, l);
            l += 16;
        }
    }
    // kernel, eight lanes at a time (shared or gathered parameters), the tail lane by lane
    let mut l = 0;
    while l + 8 <= n {
        let k = b.kp[l];
        let p = if b.kp[l + 1..l + 8].iter().all(|&q| q == k) {
            Params8::splat(&env.params[k as usize])
        } else {
            Params8::gather(env.params, &b.kp, l)
        };
        kernel8::<T>(&p, b, o, &xi1, &xi2, l);
        l += 8;
    }
    for q in l..n {
        lane::<T>(env, b, o, q, (xi1[q], xi2[q]));
    }
}

/// `lane` for eight lanes l..l+8; each operation is the one `fdpd_pair` performs, in the same
/// order.
#[inline(always)]
unsafe fn kernel8<const T: bool>(
    p: &Params8,
    b: &PairBatch,
    o: &mut PairOut,
    xi1: &[f64; BATCH],
    xi2: &[f64; BATCH],
    l: usize,
) {
    // SAFETY: l + 8 <= n <= BATCH for every load and store below.
    let ld = |a: &[f64; BATCH]| _mm512_loadu_pd(a.as_ptr().add(l));
    let set = |v: f64| _mm512_set1_pd(v);
    let (mul, add, sub) = (_mm512_mul_pd, _mm512_add_pd, _mm512_sub_pd);
    let (dx, dy, r2) = (ld(&b.dx), ld(&b.dy), ld(&b.r2));
    let (dvx, dvy) = (ld(&b.dvx), ld(&b.dvy));
    // inside = 1.0 where r2 < rc², else 0.0 (the scalar `if`)
    let inside = _mm512_maskz_mov_pd(_mm512_cmp_pd_mask::<_CMP_LT_OQ>(r2, p.rc2), set(1.0));
    // the AVX2 path's min-then-max with its operand order (the same as the scalar clamp for
    // every r2 the pair loop accepts)
    let r = _mm512_max_pd(set(1e-9), _mm512_min_pd(_mm512_sqrt_pd(r2), p.r_hi));
    let inv_r = _mm512_div_pd(set(1.0), r);
    let ex = mul(dx, inv_r);
    let ey = mul(dy, inv_r);
    let g = sub(set(1.0), mul(r, p.inv_r_cut));
    let g2 = mul(g, g);
    let fc = mul(p.a, g);
    let eu = add(mul(ex, dvx), mul(ey, dvy));
    let central = add(
        sub(fc, mul(mul(g2, p.gamma_par), eu)),
        mul(mul(g, p.sigma_par_dt), ld(xi1)),
    );
    let mut fx = mul(central, ex);
    let mut fy = mul(central, ey);
    let mut torque = _mm512_setzero_pd();
    if T {
        let wbar = ld(&b.wbar);
        let ux = add(dvx, mul(wbar, dy));
        let uy = sub(dvy, mul(wbar, dx));
        let upx = sub(ux, mul(eu, ex));
        let upy = sub(uy, mul(eu, ey));
        let s = mul(mul(g, p.sigma_perp_dt), ld(xi2));
        // −g2: flip the sign bit (AVX-512F has no `xor_pd`; that is DQ)
        let ng2 = _mm512_castsi512_pd(_mm512_xor_si512(
            _mm512_castpd_si512(g2),
            _mm512_set1_epi64(i64::MIN),
        ));
        let ng2g = mul(ng2, p.gamma_perp);
        let tx = sub(mul(ng2g, upx), mul(s, ey));
        let ty = add(mul(ng2g, upy), mul(s, ex));
        fx = add(fx, tx);
        fy = add(fy, ty);
        torque = mul(set(-0.5), sub(mul(dx, ty), mul(dy, tx)));
    }
    let vir = mul(r, fc);
    _mm512_storeu_pd(o.fx.as_mut_ptr().add(l), mul(fx, inside));
    _mm512_storeu_pd(o.fy.as_mut_ptr().add(l), mul(fy, inside));
    _mm512_storeu_pd(o.tq.as_mut_ptr().add(l), mul(torque, inside));
    _mm512_storeu_pd(o.vir.as_mut_ptr().add(l), mul(vir, inside));
}

// ---- mixed precision (`mixed.rs`): sixteen f32 lanes per 512-bit register ----

use super::mixed::{self, In, Lanes, Params};

impl Lanes for __m512 {
    const W: usize = 16;
    #[inline(always)]
    unsafe fn splat(v: f32) -> Self {
        _mm512_set1_ps(v)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32]) -> Self {
        debug_assert!(a.len() >= 16);
        _mm512_loadu_ps(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        _mm512_add_ps(self, o)
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        _mm512_sub_ps(self, o)
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        _mm512_mul_ps(self, o)
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        _mm512_div_ps(self, o)
    }
    #[inline(always)]
    unsafe fn sqrt(self) -> Self {
        _mm512_sqrt_ps(self)
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        _mm512_min_ps(self, o)
    }
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        _mm512_max_ps(self, o)
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        // AVX-512F has no `xor_ps` (that is DQ): flip the sign bit as integers
        _mm512_castsi512_ps(_mm512_xor_si512(
            _mm512_castps_si512(self),
            _mm512_set1_epi32(i32::MIN),
        ))
    }
    #[inline(always)]
    unsafe fn lt_one(self, o: Self) -> Self {
        _mm512_maskz_mov_ps(
            _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self, o),
            _mm512_set1_ps(1.0),
        )
    }
}

/// `mixed::uniform` on sixteen words: the odd integer m, converted exactly, times the scale.
#[inline(always)]
unsafe fn uniform_f32(w: __m512i) -> __m512 {
    let m = _mm512_or_si512(_mm512_srli_epi32::<7>(w), _mm512_set1_epi32(1));
    let m = _mm512_sub_epi32(m, _mm512_set1_epi32(1 << 24));
    _mm512_mul_ps(_mm512_cvtepi32_ps(m), _mm512_set1_ps(mixed::UNIFORM_SCALE))
}

/// Lanes l..l+16 of an f64 array, each rounded to f32 (`as f32`: round to nearest).
#[inline(always)]
unsafe fn load_f32(a: &[f64; BATCH], l: usize) -> __m512 {
    let lo = _mm512_cvtpd_ps(_mm512_loadu_pd(a.as_ptr().add(l)));
    let hi = _mm512_cvtpd_ps(_mm512_loadu_pd(a.as_ptr().add(l + 8)));
    _mm512_castpd_ps(_mm512_insertf64x4::<1>(
        _mm512_castpd256_pd512(_mm256_castps_pd(lo)),
        _mm256_castps_pd(hi),
    ))
}

/// Sixteen f32 lanes into lanes l..l+16 of an f64 array (exact).
#[inline(always)]
unsafe fn store_f64(a: &mut [f64; BATCH], l: usize, v: __m512) {
    let p = a.as_mut_ptr().add(l);
    let hi = _mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(v)));
    _mm512_storeu_pd(p, _mm512_cvtps_pd(_mm512_castps512_ps256(v)));
    _mm512_storeu_pd(p.add(8), _mm512_cvtps_pd(hi));
}

/// [`super::evaluate`] in mixed precision: Philox sixteen lanes per chain (two chains while
/// more than sixteen lanes are left), the kernel sixteen lanes at a time, whole registers up
/// to the first multiple of 16 at or past `n` (the lanes past `n` are computed and never read).
///
/// # Safety
/// The CPU must have AVX-512F; `b.n <= BATCH`.
#[target_feature(enable = "avx512f")]
pub unsafe fn evaluate_mixed<const T: bool>(env: &PairEnv, b: &PairBatch, o: &mut PairOut) {
    let n = b.n;
    debug_assert!(n <= BATCH);
    let mut xi1 = [0.0f32; BATCH];
    let mut xi2 = [0.0f32; BATCH];
    let (keys, s_lo, s_hi) = round_keys(env);
    // l stays a multiple of 16 (as in `evaluate`): four chains only while l + 64 <= BATCH, two
    // while l + 32 <= BATCH. Four interleaved chains against two: fdpd-walls 33.6 → 32.4 ns,
    // `--mode pairs` fdpd 1.99 → 1.57 ns a pair; three gave 32.8, eight spilled registers
    // (35.9; bench/RESULTS.md, 2026-12-24)
    let mut l = 0;
    while l < n {
        let k = if n - l > 48 {
            4
        } else if n - l > 16 {
            2
        } else {
            1
        };
        let mut w = [(_mm512_setzero_si512(), _mm512_setzero_si512()); 4];
        if k == 4 {
            w = words::<4>(b, &keys, s_lo, s_hi, l);
        } else if k == 2 {
            let w2 = words::<2>(b, &keys, s_lo, s_hi, l);
            w[..2].copy_from_slice(&w2);
        } else {
            w[0] = words::<1>(b, &keys, s_lo, s_hi, l)[0];
        }
        for (q, &(w0, w1)) in w[..k].iter().enumerate() {
            let l = l + 16 * q;
            match env.noise {
                Noise::Uniform => {
                    _mm512_storeu_ps(xi1.as_mut_ptr().add(l), uniform_f32(w0));
                    _mm512_storeu_ps(xi2.as_mut_ptr().add(l), uniform_f32(w1));
                }
                Noise::Gaussian => {
                    let mut a = [0u32; 16];
                    let mut c = [0u32; 16];
                    _mm512_storeu_si512(a.as_mut_ptr() as *mut _, w0);
                    _mm512_storeu_si512(c.as_mut_ptr() as *mut _, w1);
                    for j in 0..16 {
                        (xi1[l + j], xi2[l + j]) = mixed::unit_pair(Noise::Gaussian, a[j], c[j]);
                    }
                }
            }
        }
        l += 16 * k;
    }
    let mut l = 0;
    while l < n {
        let p = Params::<__m512>::lanes(env.params, b, l);
        let x = In {
            dx: load_f32(&b.dx, l),
            dy: load_f32(&b.dy, l),
            dvx: load_f32(&b.dvx, l),
            dvy: load_f32(&b.dvy, l),
            wbar: load_f32(&b.wbar, l),
            xi1: _mm512_loadu_ps(xi1.as_ptr().add(l)),
            xi2: _mm512_loadu_ps(xi2.as_ptr().add(l)),
        };
        let f = mixed::kernel::<__m512, T>(&p, &x);
        store_f64(&mut o.fx, l, f.fx);
        store_f64(&mut o.fy, l, f.fy);
        store_f64(&mut o.tq, l, f.tq);
        store_f64(&mut o.vir, l, f.vir);
        l += 16;
    }
}
