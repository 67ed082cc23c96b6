//! Ring springs (physics.md §5.2), bond b = k → k+1 (mod Nc) of length l_b:
//!
//! ```text
//! E_s = kBT (ks/2) Σ_b ((l_b − l0)/l0)²
//! F_k = +s (r_{k+1} − r_k),  F_{k+1} = −s (r_{k+1} − r_k),   s = (kBT ks/l0²) (l_b − l0)/l_b
//! ```
//!
//! The force loop is shared with the radial springs (`membranes::add_forces`): a bead's force
//! sums its terms in that loop's order, which the trajectory fingerprints pin.

/// Σ_b ((l_b − l0)/l0)² over the bonds of a closed ring (E_s = kBT ks/2 × this).
pub fn strain_sum(l0: f64, x: &[f64], y: &[f64]) -> f64 {
    let n = x.len();
    let mut es = 0.0;
    for k in 0..n {
        let k1 = (k + 1) % n;
        let l = ((x[k1] - x[k]).powi(2) + (y[k1] - y[k]).powi(2)).sqrt();
        es += ((l - l0) / l0).powi(2);
    }
    es
}

/// kBT ks/l0², the stiffness of [`tension`].
#[inline(always)]
pub fn stiffness(kbt: f64, ks: f64, l0: f64) -> f64 {
    kbt * ks / (l0 * l0)
}

/// s of the bond (dx, dy) = r_{k+1} − r_k: the force on bead k is s (dx, dy), on bead k+1 the
/// opposite (`ks` = [`stiffness`]).
#[inline(always)]
pub fn tension(ks: f64, l0: f64, dx: f64, dy: f64) -> f64 {
    let l = (dx * dx + dy * dy).sqrt();
    ks * (l - l0) / l
}
