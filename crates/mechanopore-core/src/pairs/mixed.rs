//! The mixed-precision pair kernel (`integrator.pair_precision = "mixed"`, physics.md §3.1):
//! the kernel of [`crate::forces::fdpd_pair`] in f32, written once ([`kernel`]) over a lane type
//! ([`Lanes`]) that is `f32` on the scalar path, `__m256` (8 lanes) on the AVX2 path and
//! `__m512` (16 lanes) on the AVX-512 path.
//!
//! Per pair: dx, dy (the f64 minimum-image differences), dvx, dvy (f64 differences of the
//! predicted velocities) and ω̄ (the f64 spin average) are rounded to f32 (round to nearest);
//! r², r, the weight Γ, the conservative, dissipative, random and rotational terms are f32; the
//! four results (force, torque, r·F^C) are converted to f64 (exactly) and the caller sums them
//! in f64 in the same lane order as in double precision. The parameters of a kind pair are its
//! f64 values rounded to f32 ([`Params::of`]).
//!
//! Random numbers: the same Philox4x32-10 block per pair per step as in double precision
//! (words 0 and 1). The uniform noise takes the top 24 bits k = w >> 8 of a word and gives
//! ξ = m · (√12 · 2⁻²⁵) with the odd integer m = 2k + 1 − 2²⁴ (exact in f32, |m| < 2²⁴): the
//! midpoints of 2²⁴ equal bins of (−√3, √3), one rounding (the multiply), symmetric, never 0,
//! variance 1 − 2⁻⁴⁸ ([`uniform`]). The Gaussian noise is the f64 value of
//! [`rng::unit_pair`] rounded to f32 (computed in f64 on every path).
//!
//! Every path performs the same IEEE f32 operations in the same order (no fused multiply–add,
//! no `rcp`/`rsqrt` estimates, no flush-to-zero; `min` and `max` with the x86 operand rule,
//! which `Lanes for f32` copies), so the three paths give the same bits; the test
//! `simd_paths_equal_scalar` (in `pairs/mod.rs`) checks it.

use super::{PairBatch, PairEnv, PairOut};
use crate::forces::PairParams;
use crate::rng::{self, Noise};

/// f32 lanes and the IEEE operations the kernel uses, each correctly rounded per lane.
///
/// # Safety
/// The methods of a SIMD implementation execute its instructions: call them only where the CPU
/// has the features (inside the path's `#[target_feature]` function).
pub(super) trait Lanes: Copy {
    /// Lanes per value.
    const W: usize;
    unsafe fn splat(v: f32) -> Self;
    /// Lanes `0..W` of `a` (at least `W` values).
    unsafe fn load(a: &[f32]) -> Self;
    unsafe fn add(self, o: Self) -> Self;
    unsafe fn sub(self, o: Self) -> Self;
    unsafe fn mul(self, o: Self) -> Self;
    unsafe fn div(self, o: Self) -> Self;
    unsafe fn sqrt(self) -> Self;
    /// x86 `minps`: `self < o ? self : o`.
    unsafe fn min(self, o: Self) -> Self;
    /// x86 `maxps`: `self > o ? self : o`.
    unsafe fn max(self, o: Self) -> Self;
    /// The sign bit flipped.
    unsafe fn neg(self) -> Self;
    /// 1.0 where `self < o` (ordered), else 0.0.
    unsafe fn lt_one(self, o: Self) -> Self;
}

/// The scalar path: one lane, plain Rust f32 (Rust never contracts to FMA).
impl Lanes for f32 {
    const W: usize = 1;
    #[inline(always)]
    unsafe fn splat(v: f32) -> Self {
        v
    }
    #[inline(always)]
    unsafe fn load(a: &[f32]) -> Self {
        a[0]
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        self + o
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        self * o
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        self / o
    }
    #[inline(always)]
    unsafe fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        -self
    }
    #[inline(always)]
    unsafe fn lt_one(self, o: Self) -> Self {
        if self < o {
            1.0
        } else {
            0.0
        }
    }
}

/// The f32 parameters of `W` lanes (one kind pair each).
#[derive(Clone, Copy)]
pub(super) struct Params<V> {
    a: V,
    gamma_par: V,
    gamma_perp: V,
    sigma_par_dt: V,
    sigma_perp_dt: V,
    inv_r_cut: V,
    /// `(r_cut * r_cut) as f32`: the mask is r² < rc² in f32.
    rc2: V,
    /// `r_cut.max(1e-9) as f32`: the upper clamp of r.
    r_hi: V,
}

/// The eight f32 values of one kind pair, in `Params` order.
#[inline(always)]
fn values(p: &PairParams) -> [f32; 8] {
    [
        p.a as f32,
        p.gamma_par as f32,
        p.gamma_perp as f32,
        p.sigma_par_dt as f32,
        p.sigma_perp_dt as f32,
        p.inv_r_cut as f32,
        (p.r_cut * p.r_cut) as f32,
        p.r_cut.max(1e-9) as f32,
    ]
}

impl<V: Lanes> Params<V> {
    /// One kind pair in every lane.
    #[inline(always)]
    pub(super) unsafe fn of(p: &PairParams) -> Self {
        let v = values(p);
        Params {
            a: V::splat(v[0]),
            gamma_par: V::splat(v[1]),
            gamma_perp: V::splat(v[2]),
            sigma_par_dt: V::splat(v[3]),
            sigma_perp_dt: V::splat(v[4]),
            inv_r_cut: V::splat(v[5]),
            rc2: V::splat(v[6]),
            r_hi: V::splat(v[7]),
        }
    }

    /// Lanes `l..l + W` of the batch (splat when they share a kind pair, else gathered lane by
    /// lane; lanes at or past `b.n` take lane `l`'s kind pair: their results are never read).
    #[inline(always)]
    pub(super) unsafe fn lanes(params: &[PairParams], b: &PairBatch, l: usize) -> Self {
        let k = b.kp[l];
        let end = b.n.min(l + V::W);
        if b.kp[l + 1..end].iter().all(|&q| q == k) {
            return Self::of(&params[k as usize]);
        }
        let mut t = [[0.0f32; 16]; 8];
        for q in 0..V::W {
            let kq = if l + q < b.n { b.kp[l + q] } else { k };
            for (row, v) in t.iter_mut().zip(values(&params[kq as usize])) {
                row[q] = v;
            }
        }
        Params {
            a: V::load(&t[0]),
            gamma_par: V::load(&t[1]),
            gamma_perp: V::load(&t[2]),
            sigma_par_dt: V::load(&t[3]),
            sigma_perp_dt: V::load(&t[4]),
            inv_r_cut: V::load(&t[5]),
            rc2: V::load(&t[6]),
            r_hi: V::load(&t[7]),
        }
    }
}

/// The inputs of `W` lanes, rounded to f32.
#[derive(Clone, Copy)]
pub(super) struct In<V> {
    pub dx: V,
    pub dy: V,
    pub dvx: V,
    pub dvy: V,
    pub wbar: V,
    pub xi1: V,
    pub xi2: V,
}

/// Force on the first particle, torque, r·F^C of `W` lanes (masked lanes exact zeros).
pub(super) struct Out<V> {
    pub fx: V,
    pub fy: V,
    pub tq: V,
    pub vir: V,
}

/// The FDPD pair kernel in f32: the operations of [`crate::forces::fdpd_pair`] and
/// [`super::lane`] (r from r², clamped; the cutoff mask multiplied in), in their order.
/// `T` = transverse terms on.
#[inline(always)]
pub(super) unsafe fn kernel<V: Lanes, const T: bool>(p: &Params<V>, x: &In<V>) -> Out<V> {
    let one = V::splat(1.0);
    let r2 = x.dx.mul(x.dx).add(x.dy.mul(x.dy));
    let inside = r2.lt_one(p.rc2);
    // masked lanes stay finite (the mask multiplies, so inf or NaN must not appear)
    let r = V::splat(1e-9).max(r2.sqrt().min(p.r_hi));
    let inv_r = one.div(r);
    let ex = x.dx.mul(inv_r);
    let ey = x.dy.mul(inv_r);
    let g = one.sub(r.mul(p.inv_r_cut));
    let g2 = g.mul(g);
    let fc = p.a.mul(g);
    let eu = ex.mul(x.dvx).add(ey.mul(x.dvy));
    let central = fc
        .sub(g2.mul(p.gamma_par).mul(eu))
        .add(g.mul(p.sigma_par_dt).mul(x.xi1));
    let mut fx = central.mul(ex);
    let mut fy = central.mul(ey);
    let mut tq = V::splat(0.0);
    if T {
        let ux = x.dvx.add(x.wbar.mul(x.dy));
        let uy = x.dvy.sub(x.wbar.mul(x.dx));
        let upx = ux.sub(eu.mul(ex));
        let upy = uy.sub(eu.mul(ey));
        let s = g.mul(p.sigma_perp_dt).mul(x.xi2);
        let ng2g = g2.neg().mul(p.gamma_perp);
        let tx = ng2g.mul(upx).sub(s.mul(ey));
        let ty = ng2g.mul(upy).add(s.mul(ex));
        fx = fx.add(tx);
        fy = fy.add(ty);
        tq = V::splat(-0.5).mul(x.dx.mul(ty).sub(x.dy.mul(tx)));
    }
    let vir = r.mul(fc);
    Out {
        fx: fx.mul(inside),
        fy: fy.mul(inside),
        tq: tq.mul(inside),
        vir: vir.mul(inside),
    }
}

/// √12 · 2⁻²⁵ in f32 (√12 rounded to f32, then scaled exactly).
pub(super) const UNIFORM_SCALE: f32 = (3.464_101_615_137_754_6f64 as f32) / 33_554_432.0;

/// The odd integer m = 2 (w >> 8) + 1 − 2²⁴ of a Philox word, |m| < 2²⁴ (so `m as f32` is
/// exact): `(w >> 7) | 1` is 2 (w >> 8) + 1.
#[inline(always)]
pub(super) fn uniform_int(w: u32) -> i32 {
    ((w >> 7) | 1) as i32 - (1 << 24)
}

/// The f32 uniform noise of a Philox word: m · √12 · 2⁻²⁵ (module docs).
#[inline(always)]
pub(super) fn uniform(w: u32) -> f32 {
    uniform_int(w) as f32 * UNIFORM_SCALE
}

/// The f32 unit-variance pair (ξ1, ξ2) of Philox output words 0 and 1.
#[inline(always)]
pub(super) fn unit_pair(noise: Noise, w0: u32, w1: u32) -> (f32, f32) {
    match noise {
        Noise::Uniform => (uniform(w0), uniform(w1)),
        Noise::Gaussian => {
            let (a, c) = rng::unit_pair(Noise::Gaussian, [w0, w1, 0, 0]);
            (a as f32, c as f32)
        }
    }
}

/// The f32 noise of lane `l`.
#[inline(always)]
fn lane_noise(env: &PairEnv, b: &PairBatch, l: usize) -> (f32, f32) {
    let w = super::lane_words(env, b, l);
    unit_pair(env.noise, w[0], w[1])
}

/// Lane `l` on the scalar path (also the reference for the SIMD paths), with the f32
/// parameters `p` of its kind pair.
#[inline(always)]
fn lane<const T: bool>(env: &PairEnv, b: &PairBatch, o: &mut PairOut, l: usize, p: &Params<f32>) {
    let (xi1, xi2) = lane_noise(env, b, l);
    let x = In {
        dx: b.dx[l] as f32,
        dy: b.dy[l] as f32,
        dvx: b.dvx[l] as f32,
        dvy: b.dvy[l] as f32,
        wbar: b.wbar[l] as f32,
        xi1,
        xi2,
    };
    // SAFETY: `f32` lanes execute no special instructions.
    let f = unsafe { kernel::<f32, T>(p, &x) };
    o.fx[l] = f.fx as f64;
    o.fy[l] = f.fy as f64;
    o.tq[l] = f.tq as f64;
    o.vir[l] = f.vir as f64;
}

/// The scalar mixed path: lanes `0..b.n`.
pub(super) fn evaluate_scalar<const T: bool>(env: &PairEnv, b: &PairBatch, o: &mut PairOut) {
    // the f32 parameters are rounded again only where the kind pair changes
    let mut kp = u32::MAX;
    // SAFETY: `f32` lanes execute no special instructions.
    let mut p = unsafe { Params::<f32>::of(&env.params[0]) };
    for l in 0..b.n {
        if b.kp[l] != kp {
            kp = b.kp[l];
            // SAFETY: as above.
            p = unsafe { Params::of(&env.params[kp as usize]) };
        }
        lane::<T>(env, b, o, l, &p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 uniform noise: exact bin midpoints, symmetric, never 0, within (−√3, √3).
    #[test]
    fn uniform_bins() {
        let s3 = 3.0f64.sqrt();
        for w in [
            0u32,
            1,
            255,
            256,
            0x7fff_ffff,
            0x8000_0000,
            u32::MAX - 255,
            u32::MAX,
        ] {
            let m = uniform_int(w);
            let k = (w >> 8) as f64;
            assert_eq!(m as f64 * 2f64.powi(-25), (k + 0.5) / 16_777_216.0 - 0.5);
            let x = uniform(w);
            assert!(x != 0.0 && (x as f64).abs() < s3, "w {w:#x}: {x}");
            assert_eq!(uniform(w), -uniform(!w), "w {w:#x} symmetric");
        }
        assert_eq!(uniform(0), -uniform(u32::MAX));
    }
}
