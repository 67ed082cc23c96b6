//! Radial springs from each ring bead to the centre bead (physics.md §5.2, \[C\]), at distance
//! d_k = |r_k − r_centre|:
//!
//! ```text
//! E_r = kBT (kR/2) Σ_k ((d_k − R0)/R0)²
//! F_k = t (r_k − r_centre),  F_centre = −Σ_k t (r_k − r_centre),   t = −(kBT kR/R0²) (d_k − R0)/d_k
//! ```
//!
//! The force loop is shared with the ring springs (`membranes::add_forces`).

/// Σ_k ((d_k − R0)/R0)² over the beads (E_r = kBT kR/2 × this).
pub fn strain_sum(r0: f64, cx: f64, cy: f64, x: &[f64], y: &[f64]) -> f64 {
    let mut er = 0.0;
    for k in 0..x.len() {
        let d = ((x[k] - cx).powi(2) + (y[k] - cy).powi(2)).sqrt();
        er += ((d - r0) / r0).powi(2);
    }
    er
}

/// kBT kR/R0², the stiffness of [`pull`].
#[inline(always)]
pub fn stiffness(kbt: f64, kr: f64, r0: f64) -> f64 {
    kbt * kr / (r0 * r0)
}

/// t of bead k at (rx, ry) = r_k − r_centre: the force on the bead is t (rx, ry), on the centre
/// the opposite (`kr` = [`stiffness`]).
#[inline(always)]
pub fn pull(kr: f64, r0: f64, rx: f64, ry: f64) -> f64 {
    let d = (rx * rx + ry * ry).sqrt();
    -kr * (d - r0) / d
}
