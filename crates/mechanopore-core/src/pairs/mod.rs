//! Batched evaluation of the FDPD pair kernel: the noise (Philox4x32-10) and the forces of up to
//! [`BATCH`] pairs at once, on one of three paths chosen at run time ([`SimdPath`]): AVX-512
//! (`avx512.rs`: sixteen Philox blocks per 512-bit register, eight pairs per 512-bit double
//! register), AVX2 (`avx2.rs`: eight blocks, four pairs) and the scalar reference here.
//!
//! The paths are bitwise identical: the SIMD paths perform, lane by lane, exactly the IEEE
//! operations of `lane` ([`fdpd_pair`], [`rng::unit_pair`]) in the same order (no fused
//! multiply–add, no approximate reciprocal or square root, no flush-to-zero), so the machine a
//! run happens on never changes its trajectory. Only the evaluation of a batch's independent
//! pairs is vectorised; the caller adds the results to the particles in lane (pair) order. The
//! Gaussian noise's Box–Muller step uses `portable.rs`'s `ln` and `sin_cos` (the same bits on
//! every platform) and stays scalar on every path. The tests `simd_paths_equal_scalar` (here) and `tests/simd_paths.rs` (whole
//! trajectories) check this.
//!
//! Two precisions ([`PairEnv::precision`], the model's `pair_precision`): `Double`, the f64
//! kernel above (AVX-512: eight pairs per register, AVX2: four), and `Mixed`, the f32 kernel of
//! `mixed.rs`, written once over a lane type (`f32`, `__m256`, `__m512`: one, eight, sixteen
//! pairs per operation), with the same contract: every path gives the scalar path's bits.
//!
//! The path is the best the CPU has (`is_x86_feature_detected!`), unless the environment
//! variable `MECHANOPORE_SIMD` = `scalar` | `avx2` | `avx512` (read once, at the first pair
//! evaluation) or [`set_simd_path`] asks for a lower one. A path the CPU lacks is never taken:
//! asking for it gives the best one below it. `scalar` also turns off the AVX2 candidate scan
//! of the pair loop ([`have_avx2`]), so that it runs the code of a CPU without AVX2.

use crate::forces::{fdpd_pair, PairParams};
use crate::model::PairPrecision;
use crate::rng::{self, Noise, Stream};
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::OnceLock;

/// Pairs evaluated per call. 256 rather than 64: a flush evaluates whole groups of sixteen
/// lanes and has a fixed cost (the preparation's tail, the kernel's set-up), which four times
/// fewer flushes share; the batch (about 30 KB with its noise) still fits the L1 cache. Alternated
/// runs on a Zen 5 machine (bench/RESULTS.md, 2026-12-24): fdpd-walls 35.5 → 33.6–34.0 ns
/// mixed, 37.9 → 35.5 double; 512 was slower again (30.6 against 29.8 ns for dpd). Batch
/// boundaries change no bit: every slot receives its terms in list order either way.
pub const BATCH: usize = 256;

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
    /// dx² + dy² in f64: read by the double kernels only (the mixed kernel recomputes r² in
    /// f32 from the rounded dx, dy), so the AVX2 scan fills it only in double precision.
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
    /// f64 kernel (`Double`) or the f32 kernel of `mixed.rs` (`Mixed`).
    pub precision: PairPrecision,
}

/// The implementations of [`evaluate`], lowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdPath {
    /// The reference: one lane at a time, plain Rust.
    Scalar = 1,
    /// AVX2: 8 Philox blocks, 4 pairs per instruction.
    Avx2 = 2,
    /// AVX-512F: 16 Philox blocks, 8 pairs per instruction.
    Avx512 = 3,
}

impl SimdPath {
    /// Every path, lowest first.
    pub const ALL: [SimdPath; 3] = [SimdPath::Scalar, SimdPath::Avx2, SimdPath::Avx512];

    /// The name `MECHANOPORE_SIMD` takes.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Scalar => "scalar",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx512 => "avx512",
        }
    }

    /// The path of a `MECHANOPORE_SIMD` value (case and surrounding blanks ignored).
    pub fn parse(s: &str) -> Option<SimdPath> {
        let s = s.trim().to_ascii_lowercase();
        SimdPath::ALL.into_iter().find(|p| p.name() == s)
    }

    fn from_u8(v: u8) -> Option<SimdPath> {
        SimdPath::ALL.into_iter().find(|&p| p as u8 == v)
    }

    /// Whether this CPU can run the path.
    pub fn supported(self) -> bool {
        self <= best_simd_path()
    }
}

/// The best path this CPU can run (checked once; the answer never changes).
pub fn best_simd_path() -> SimdPath {
    static BEST: OnceLock<SimdPath> = OnceLock::new();
    *BEST.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return SimdPath::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return SimdPath::Avx2;
            }
        }
        SimdPath::Scalar
    })
}

/// The path of `MECHANOPORE_SIMD`, or the best one when it is unset (read once). An unknown
/// value is reported on stderr once and ignored.
fn env_simd_path() -> SimdPath {
    static ENV: OnceLock<SimdPath> = OnceLock::new();
    *ENV.get_or_init(|| match std::env::var("MECHANOPORE_SIMD") {
        Ok(v) if !v.trim().is_empty() => SimdPath::parse(&v).unwrap_or_else(|| {
            eprintln!("mechanopore: MECHANOPORE_SIMD={v:?} is not scalar, avx2 or avx512; ignored");
            SimdPath::Avx512
        }),
        // the highest path: `simd_path` lowers it to the best the CPU has
        _ => SimdPath::Avx512,
    })
}

/// 0: no override (the environment's choice); else a `SimdPath` discriminant.
static OVERRIDE: AtomicU8 = AtomicU8::new(0);

/// Forces a path for the whole process (tests and benchmarks); `None` returns to the
/// environment's choice. Returns the path [`evaluate`] now takes (the best the CPU has at or
/// below the one asked for). All paths give the same bits, so this never changes a result.
pub fn set_simd_path(path: Option<SimdPath>) -> SimdPath {
    OVERRIDE.store(path.map_or(0, |p| p as u8), Ordering::Relaxed);
    simd_path()
}

/// The path [`evaluate`] takes when asked for SIMD: the one asked for ([`set_simd_path`], else
/// `MECHANOPORE_SIMD`, else the best), lowered to what the CPU has.
#[inline]
pub fn simd_path() -> SimdPath {
    let want = SimdPath::from_u8(OVERRIDE.load(Ordering::Relaxed)).unwrap_or_else(env_simd_path);
    want.min(best_simd_path())
}

/// Whether the AVX2 code of the pair loop (its candidate scan and this module's SIMD paths)
/// may run: the CPU has AVX2 and the scalar path is not forced. `true` implies the CPU has
/// AVX2, at every call.
pub fn have_avx2() -> bool {
    simd_path() >= SimdPath::Avx2
}

/// Evaluates lanes `0..b.n` into `o`. Pairs whose kind pair has a cutoff below √r2 (masked
/// kinds) give exact zeros. `T` = transverse terms on (full FDPD). `simd` asks for the SIMD
/// path of [`simd_path`] (`false`: the scalar path); every path gives the same bits.
#[inline]
pub fn evaluate<const T: bool>(env: &PairEnv, b: &PairBatch, o: &mut PairOut, simd: bool) {
    assert!(b.n <= BATCH);
    let path = if simd { simd_path() } else { SimdPath::Scalar };
    evaluate_on::<T>(path, env, b, o);
}

/// `evaluate` on `path`, which must be supported here (else the scalar path runs).
#[inline]
fn evaluate_on<const T: bool>(path: SimdPath, env: &PairEnv, b: &PairBatch, o: &mut PairOut) {
    if env.precision == PairPrecision::Mixed {
        return evaluate_mixed_on::<T>(path, env, b, o);
    }
    #[cfg(target_arch = "x86_64")]
    match path.min(best_simd_path()) {
        // SAFETY: the CPU has AVX-512F (best_simd_path); the function reads and writes only
        // inside the fixed-size arrays of `b` and `o`, lanes 0..b.n, b.n <= BATCH (asserted).
        SimdPath::Avx512 => return unsafe { avx512::evaluate::<T>(env, b, o) },
        // SAFETY: as above, with AVX2.
        SimdPath::Avx2 => return unsafe { avx2::evaluate::<T>(env, b, o) },
        SimdPath::Scalar => {}
    }
    let _ = path;
    evaluate_scalar::<T>(env, b, o, 0, b.n);
}

/// `evaluate_on` in mixed precision (`mixed.rs`).
#[inline]
fn evaluate_mixed_on<const T: bool>(path: SimdPath, env: &PairEnv, b: &PairBatch, o: &mut PairOut) {
    #[cfg(target_arch = "x86_64")]
    match path.min(best_simd_path()) {
        // SAFETY: the CPU has AVX-512F (best_simd_path); the function reads and writes only
        // inside the fixed-size arrays of `b` and `o`, b.n <= BATCH (asserted by the caller).
        SimdPath::Avx512 => return unsafe { avx512::evaluate_mixed::<T>(env, b, o) },
        // SAFETY: as above, with AVX2.
        SimdPath::Avx2 => return unsafe { avx2::evaluate_mixed::<T>(env, b, o) },
        SimdPath::Scalar => {}
    }
    let _ = path;
    mixed::evaluate_scalar::<T>(env, b, o);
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

/// The Philox4x32-10 block of lane `l`'s pair at this step (counter: min id, max id, step low
/// and high words; key: the seed's pair stream), in both precisions.
#[inline(always)]
pub(super) fn lane_words(env: &PairEnv, b: &PairBatch, l: usize) -> [u32; 4] {
    let ctr = [
        b.id_lo[l],
        b.id_hi[l],
        env.step as u32,
        (env.step >> 32) as u32,
    ];
    rng::philox4x32_10(ctr, rng::key(env.seed, Stream::Pair))
}

#[inline(always)]
fn lane_noise(env: &PairEnv, b: &PairBatch, l: usize) -> (f64, f64) {
    rng::unit_pair(env.noise, lane_words(env, b, l))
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
#[cfg(target_arch = "x86_64")]
mod avx512;
mod mixed;

#[cfg(test)]
mod tests {
    use super::*;

    struct Rnd(u64);
    impl Rnd {
        fn f(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The kind-pair table of the tests: two full-FDPD kinds, one with a shorter cutoff (its
    /// pairs beyond 0.8 are masked), a DPD kind pair (γ⊥ = 0) and one that never interacts.
    fn params() -> [PairParams; 4] {
        [
            PairParams::new(50.0, 45.0, 45.0, 1.0, 0.1, 0.005),
            PairParams::new(25.0, 4.5, 0.0, 1.2, 0.1, 0.01),
            PairParams::new(50.0, 45.0, 45.0, 0.8, 0.1, 0.005),
            PairParams::new(0.0, 0.0, 0.0, 1.0, 0.1, 0.005),
        ]
    }

    /// `n` random pairs with dx, dy uniform in [−1.2, 1.2) (many beyond a kind's cutoff) and
    /// distinct ids, lanes `0..40` of kind pair 0 and the rest random among the first `nk`; lanes
    /// past `n` filled too (they must be ignored). Every 7th lane is an edge case: r at a cutoff,
    /// an ulp either side of it, or tiny.
    fn random_batch(seed: u64, n: usize, nk: usize) -> PairBatch {
        let mut g = Rnd(seed ^ 0x9e37_79b9_7f4a_7c15);
        let mut b = PairBatch {
            n,
            ..Default::default()
        };
        for l in 0..BATCH {
            let (dx, dy) = (2.4 * g.f() - 1.2, 2.4 * g.f() - 1.2);
            b.dx[l] = dx;
            b.dy[l] = dy;
            b.r2[l] = dx * dx + dy * dy;
            b.dvx[l] = g.f() - 0.5;
            b.dvy[l] = g.f() - 0.5;
            b.wbar[l] = 4.0 * g.f() - 2.0;
            let a = (g.f() * 4.2e9) as u32;
            let c = (g.f() * 4.2e9) as u32;
            // identical ids never form a pair
            let c = if c == a { a ^ 1 } else { c };
            b.id_lo[l] = a.min(c);
            b.id_hi[l] = a.max(c);
            b.kp[l] = if l < 40 {
                0
            } else {
                (g.f() * nk as f64) as u32
            };
            if l % 7 == 3 {
                // r at a cutoff: exactly rc (masked), an ulp below, an ulp above
                let rc = [1.0f64, 1.2, 0.8][l % 3];
                let r2 = match (l / 7) % 4 {
                    0 => rc * rc,
                    1 => f64::from_bits((rc * rc).to_bits() - 1),
                    2 => f64::from_bits((rc * rc).to_bits() + 1),
                    // tiny r: clamped to 1e-9
                    _ => 1e-300,
                };
                b.r2[l] = r2;
                b.dx[l] = r2.sqrt() * 0.6;
                b.dy[l] = -r2.sqrt() * 0.8;
            }
        }
        // the extreme ids
        b.id_lo[5] = 0;
        b.id_hi[5] = u32::MAX;
        b
    }

    fn same(a: &PairOut, c: &PairOut, n: usize, torque: bool, what: &str) {
        for l in 0..n {
            assert_eq!(a.fx[l].to_bits(), c.fx[l].to_bits(), "{what}: fx lane {l}");
            assert_eq!(a.fy[l].to_bits(), c.fy[l].to_bits(), "{what}: fy lane {l}");
            assert_eq!(
                a.vir[l].to_bits(),
                c.vir[l].to_bits(),
                "{what}: vir lane {l}"
            );
            if torque {
                assert_eq!(a.tq[l].to_bits(), c.tq[l].to_bits(), "{what}: tq lane {l}");
            }
        }
    }

    /// Every SIMD path the CPU has is bitwise the scalar path (noise, kernel, masking), both
    /// noises, both kernels, full and partial batches, shared and mixed kind pairs.
    #[test]
    fn simd_paths_equal_scalar() {
        let params = params();
        let paths: Vec<SimdPath> = SimdPath::ALL
            .into_iter()
            .filter(|p| *p != SimdPath::Scalar && p.supported())
            .collect();
        eprintln!("paths checked against scalar: {paths:?}");
        let mut edge = 0;
        for (noise, precision) in [Noise::Uniform, Noise::Gaussian]
            .into_iter()
            .flat_map(|n| PairPrecision::ALL.map(|p| (n, p)))
        {
            for seed in 0..40u64 {
                let n =
                    [BATCH, 61, 1, 0, 7, 8, 9, 16, 17, 33, 63, 100, BATCH - 1][seed as usize % 13];
                let nk = [1, 2, 4][seed as usize % 3];
                let b = random_batch(seed, n, nk);
                let env = PairEnv {
                    params: &params,
                    seed: seed as u32 * 77,
                    step: seed * 0x1_0000_0003,
                    noise,
                    precision,
                };
                let mut want = PairOut::default();
                for &path in &paths {
                    let what = format!("{path:?} {noise:?} {precision:?} seed {seed} n {n}");
                    let mut got = PairOut::default();
                    evaluate_on::<true>(SimdPath::Scalar, &env, &b, &mut want);
                    evaluate_on::<true>(path, &env, &b, &mut got);
                    same(&got, &want, n, true, &what);
                    evaluate_on::<false>(SimdPath::Scalar, &env, &b, &mut want);
                    evaluate_on::<false>(path, &env, &b, &mut got);
                    same(&got, &want, n, false, &what);
                }
                edge += (0..n).filter(|l| l % 7 == 3).count();
            }
        }
        assert!(edge > 100);
    }

    /// The kernel's edge lanes give what the reference says: exact zeros at and beyond a kind's
    /// cutoff, finite forces for a tiny r, the same bits from every path.
    #[test]
    fn edge_lanes() {
        let params = params();
        let mut b = PairBatch {
            n: 16,
            ..Default::default()
        };
        let r2s = [
            1.0,
            f64::from_bits(1.0f64.to_bits() - 1),
            f64::from_bits(1.0f64.to_bits() + 1),
            1e-300,
            0.64,
            f64::from_bits(0.64f64.to_bits() - 1),
            0.25,
            5e-324,
        ];
        for l in 0..16 {
            let r2: f64 = r2s[l % 8];
            b.r2[l] = r2;
            b.dx[l] = r2.sqrt();
            b.dy[l] = 0.0;
            b.dvx[l] = -1.0;
            b.dvy[l] = 0.5;
            b.wbar[l] = 1.0;
            b.id_lo[l] = l as u32;
            b.id_hi[l] = 100 + l as u32;
            b.kp[l] = if l < 8 { 0 } else { 2 };
        }
        for precision in PairPrecision::ALL {
            let env = PairEnv {
                params: &params,
                seed: 3,
                step: 9,
                noise: Noise::Uniform,
                precision,
            };
            let mut want = PairOut::default();
            evaluate_on::<true>(SimdPath::Scalar, &env, &b, &mut want);
            for l in 0..16 {
                let rc = params[b.kp[l] as usize].r_cut;
                // in f32, r² is that of the rounded dx: the mask is r² < rc² in f32
                let masked = match precision {
                    PairPrecision::Double => b.r2[l] >= rc.powi(2),
                    PairPrecision::Mixed => {
                        (b.dx[l] as f32).powi(2) >= (rc * rc) as f32 && b.dy[l] == 0.0
                    }
                };
                if masked {
                    assert!(want.fx[l] == 0.0 && want.vir[l] == 0.0, "lane {l}");
                }
                assert!(want.fx[l].is_finite() && want.tq[l].is_finite(), "lane {l}");
            }
            for path in SimdPath::ALL.into_iter().filter(|p| p.supported()) {
                let mut got = PairOut::default();
                evaluate_on::<true>(path, &env, &b, &mut got);
                same(&got, &want, b.n, true, path.name());
            }
        }
    }

    /// Mixed precision gives the forces of double precision to f32 precision: for random pairs
    /// (both kernels, both noises), every component of the force, the torque and r·F^C agree
    /// within 1e-6 × the lane's scale: the sum of the magnitudes of its terms at Γ = 1
    /// (a + γ∥ |u| + σ∥ |ξ1| + γ⊥ |u| + σ⊥ |ξ2|, |u| = |Δv| + |ω̄| r; times r for the torque
    /// and the virial), since Γ = 1 − r/rc carries an absolute f32 error of about 2⁻²⁴ however
    /// small it is. The noises differ by the f32 noise's 24-bit resolution (≤ 2⁻²⁴ √12 for
    /// uniform), inside that.
    #[test]
    fn mixed_agrees_with_double_to_f32_precision() {
        const TOL: f64 = 1e-6;
        let params = params();
        let mut worst = 0.0f64;
        let mut differ = 0;
        for noise in [Noise::Uniform, Noise::Gaussian] {
            for seed in 0..60u64 {
                let b = random_batch(1000 + seed, BATCH, [1, 2, 4][seed as usize % 3]);
                let env = |precision| PairEnv {
                    params: &params,
                    seed: seed as u32,
                    step: seed * 31,
                    noise,
                    precision,
                };
                for transverse in [false, true] {
                    let (mut d, mut m) = (PairOut::default(), PairOut::default());
                    let (ed, em) = (env(PairPrecision::Double), env(PairPrecision::Mixed));
                    if transverse {
                        evaluate_on::<true>(SimdPath::Scalar, &ed, &b, &mut d);
                        evaluate_on::<true>(simd_path(), &em, &b, &mut m);
                    } else {
                        evaluate_on::<false>(SimdPath::Scalar, &ed, &b, &mut d);
                        evaluate_on::<false>(simd_path(), &em, &b, &mut m);
                    }
                    for l in 0..b.n {
                        let p = &params[b.kp[l] as usize];
                        let r = b.r2[l].sqrt().max(1e-9);
                        if r >= p.r_cut {
                            // beyond the cutoff double masks; mixed may unmask a pair an f32
                            // ulp inside, where Γ ≈ 1e-7: inside TOL too, but not checked
                            continue;
                        }
                        let (xi1, xi2) = rng::pair_noise(
                            env(PairPrecision::Double).seed,
                            noise,
                            env(PairPrecision::Double).step,
                            b.id_lo[l],
                            b.id_hi[l],
                        );
                        let u = b.dvx[l].hypot(b.dvy[l]) + b.wbar[l].abs() * r;
                        let mut scale = p.a + p.gamma_par * u + p.sigma_par_dt * xi1.abs();
                        if transverse {
                            scale += p.gamma_perp * u + p.sigma_perp_dt * xi2.abs();
                        }
                        let scale = scale.max(1e-30);
                        let mut check = |what: &str, a: f64, c: f64, s: f64| {
                            let e = (a - c).abs() / s;
                            worst = worst.max(e);
                            assert!(
                                e <= TOL,
                                "{what} lane {l} seed {seed} {noise:?} T={transverse}: \
                                 mixed {a} double {c} (relative {e:.2e})"
                            );
                        };
                        differ += usize::from(m.fx[l] != d.fx[l]);
                        check("fx", m.fx[l], d.fx[l], scale);
                        check("fy", m.fy[l], d.fy[l], scale);
                        check("vir", m.vir[l], d.vir[l], scale * r);
                        if transverse {
                            check("tq", m.tq[l], d.tq[l], scale * r);
                        }
                    }
                }
            }
        }
        eprintln!("largest mixed − double difference: {worst:.2e} of the lane's scale");
        // the mixed path ran (f32 results are not the f64 ones)
        assert!(differ > 1000, "only {differ} lanes differ");
    }

    #[test]
    fn path_names() {
        for p in SimdPath::ALL {
            assert_eq!(SimdPath::parse(p.name()), Some(p));
            assert_eq!(
                SimdPath::parse(&format!(" {} ", p.name().to_uppercase())),
                Some(p)
            );
        }
        assert_eq!(SimdPath::parse("sse2"), None);
        assert!(SimdPath::Scalar.supported());
    }
}
