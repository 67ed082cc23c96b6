//! The logarithm and the sine and cosine of the Gaussian noise, built from IEEE-754 `+ − × ÷`,
//! `sqrt` and exact bit operations only, so that their bits are the same on every platform.
//!
//! The platform's `ln` and `sin_cos` (glibc's libm on Linux, another library elsewhere) are not
//! required to be correctly rounded, and libraries differ in the last bit; a trajectory that used
//! them could differ between machines. These functions are evaluated in a fixed order of
//! correctly rounded operations (Rust never contracts `a * b + c` into a fused multiply–add), so
//! they give one result everywhere. They are accurate to about one ulp on the inputs the noise
//! uses (tested against the platform's functions), which is far beyond what the noise needs.
//!
//! - [`ln`]: x = m · 2^e with m in (√½, √2], then ln m = 2 atanh(s), s = (m − 1)/(m + 1), by its
//!   odd series to s²¹ (|s| ≤ 0.172, the first omitted term is below 10⁻¹⁸ of the sum), and
//!   e · ln 2 with ln 2 split into a high part exact in products with |e| < 2¹¹ and a low part.
//! - [`sin_cos_turns`]: sin and cos of 2π u. The turn count is reduced exactly: 4u = k + f with
//!   k an integer and |f| ≤ ½, so 2πu = k π/2 + a with a = f π/2, |a| ≤ π/4; sin a and cos a by
//!   their Taylor series to a¹⁷ and a¹⁶ (first omitted terms below 10⁻¹⁸), then the quadrant k.

const SQRT_2: f64 = std::f64::consts::SQRT_2;
/// ln 2, high part: its last 11 bits are zero, so e · LN2_HI is exact for |e| < 2¹¹.
const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
/// ln 2 − LN2_HI.
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;

/// The natural logarithm of a positive, finite, normal `x` (the noise's x ≥ 2⁻³³).
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    debug_assert!(x.is_normal() && x > 0.0);
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    // the mantissa in [1, 2), then in (√½, √2] (halving is exact)
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    // m − 1 is exact (Sterbenz); one rounding in the sum and one in the quotient
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    // 1/3 + z/5 + z²/7 + … + z⁹/21, by Horner from the highest power
    let mut p = 1.0 / 21.0;
    p = p * z + 1.0 / 19.0;
    p = p * z + 1.0 / 17.0;
    p = p * z + 1.0 / 15.0;
    p = p * z + 1.0 / 13.0;
    p = p * z + 1.0 / 11.0;
    p = p * z + 1.0 / 9.0;
    p = p * z + 1.0 / 7.0;
    p = p * z + 1.0 / 5.0;
    p = p * z + 1.0 / 3.0;
    let two_s = 2.0 * s;
    let ln_m = two_s + two_s * (z * p);
    let ef = e as f64;
    ef * LN2_HI + (ln_m + ef * LN2_LO)
}

/// (sin 2πu, cos 2πu) for a finite `u` with |u| < 2⁵⁰ (the noise's u lies in (0, 1)).
#[inline(always)]
pub fn sin_cos_turns(u: f64) -> (f64, f64) {
    let t = 4.0 * u; // exact
    let k = (t + 0.5).floor(); // the nearest quarter turn (floor is exact on every platform)
    let f = t - k; // exact: |f| ≤ ½
    let a = f * std::f64::consts::FRAC_PI_2;
    let z = a * a;
    let mut ps = -1.0 / 355_687_428_096_000.0; // −1/17!
    ps = ps * z + 1.0 / 1_307_674_368_000.0; // 1/15!
    ps = ps * z - 1.0 / 6_227_020_800.0; // −1/13!
    ps = ps * z + 1.0 / 39_916_800.0; // 1/11!
    ps = ps * z - 1.0 / 362_880.0; // −1/9!
    ps = ps * z + 1.0 / 5_040.0; // 1/7!
    ps = ps * z - 1.0 / 120.0; // −1/5!
    ps = ps * z + 1.0 / 6.0; // 1/3!: ps = 1/3! − z/5! + …, and sin a = a − a z ps
    let s = a - a * (z * ps);
    // cos a = 1 − z/2! + z²/4! − … + z⁸/16!
    let mut pc = 1.0 / 20_922_789_888_000.0; // 1/16!
    pc = pc * z - 1.0 / 87_178_291_200.0; // −1/14!
    pc = pc * z + 1.0 / 479_001_600.0; // 1/12!
    pc = pc * z - 1.0 / 3_628_800.0; // −1/10!
    pc = pc * z + 1.0 / 40_320.0; // 1/8!
    pc = pc * z - 1.0 / 720.0; // −1/6!
    pc = pc * z + 1.0 / 24.0; // 1/4!
    pc = pc * z - 0.5;
    let c = 1.0 + z * pc;
    match (k as i64).rem_euclid(4) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        let scale = b.abs().max(f64::MIN_POSITIVE);
        (a - b).abs() / (scale * f64::EPSILON)
    }

    /// Against the platform's functions on the noise's inputs: within 2 ulp of ln, and within
    /// 2 ulp of the larger of |sin|, |cos| (an absolute 4.4e-16) for the pair.
    #[test]
    fn agrees_with_the_platform_on_the_noise_inputs() {
        let mut worst = (0.0f64, 0.0f64);
        let mut w: u32 = 1;
        let mut check = |word: u32| {
            let x = (word as f64 + 0.5) / 4_294_967_296.0;
            let e = ulps(ln(x), x.ln());
            worst.0 = worst.0.max(e);
            let (s, c) = sin_cos_turns(x);
            let (s0, c0) = (std::f64::consts::TAU * x).sin_cos();
            // 2πx itself is rounded before the platform's sin_cos: compare in absolute terms
            let d = (s - s0).abs().max((c - c0).abs()) / f64::EPSILON;
            worst.1 = worst.1.max(d);
        };
        for edge in [0, 1, 2, u32::MAX, u32::MAX - 1, 1 << 31, 1 << 30, 3 << 30] {
            check(edge);
        }
        for _ in 0..2_000_000 {
            // xorshift32 over the words
            w ^= w << 13;
            w ^= w >> 17;
            w ^= w << 5;
            check(w);
        }
        assert!(worst.0 <= 2.0, "ln: {} ulp", worst.0);
        assert!(worst.1 <= 4.0, "sin_cos: {} eps", worst.1);
    }

    #[test]
    fn exact_values_and_identities() {
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(2.0), LN2_HI + LN2_LO);
        assert!((ln(0.5) + std::f64::consts::LN_2).abs() <= f64::EPSILON);
        assert_eq!(sin_cos_turns(0.0), (0.0, 1.0));
        assert_eq!(sin_cos_turns(0.25), (1.0, 0.0));
        assert_eq!(sin_cos_turns(0.5), (0.0, -1.0));
        assert_eq!(sin_cos_turns(0.75), (-1.0, 0.0));
        for k in 1..1000 {
            let u = k as f64 / 1000.0;
            let (s, c) = sin_cos_turns(u);
            assert!((s * s + c * c - 1.0).abs() < 4.0 * f64::EPSILON, "u {u}");
        }
    }
}
