//! The area term (physics.md §5.2, [C: n_A]): the area A of the bead polygon (shoelace) held
//! near A0, counted n_A times (1 = one global term, decision 14):
//!
//! ```text
//! E_A = n_A kBT (kA/2) ((A − A0)/A0)²
//! ∂A/∂x_k = ½ (y_{k+1} − y_{k−1}),  ∂A/∂y_k = ½ (x_{k−1} − x_{k+1})
//! ```

use super::CapsuleModel;

/// Polygon area (shoelace, positive for counter-clockwise).
pub fn area(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len();
    let mut a = 0.0;
    for k in 0..n {
        let k1 = (k + 1) % n;
        a += x[k] * y[k1] - x[k1] * y[k];
    }
    0.5 * a
}

/// ((A − A0)/A0)² (E_A = n_A kBT kA/2 × this).
pub fn strain2(a0: f64, x: &[f64], y: &[f64]) -> f64 {
    ((area(x, y) - a0) / a0).powi(2)
}

/// Adds −∇E_A to `fx`, `fy`.
pub fn add_forces(
    c: &CapsuleModel,
    kbt: f64,
    x: &[f64],
    y: &[f64],
    fx: &mut [f64],
    fy: &mut [f64],
) {
    let n = x.len();
    let a = area(x, y);
    let g = -c.area_terms * kbt * c.area_constant * (a - c.area_ref) / (c.area_ref * c.area_ref);
    for k in 0..n {
        let (kp, km) = ((k + 1) % n, (k + n - 1) % n);
        fx[k] += g * 0.5 * (y[kp] - y[km]);
        fy[k] += g * 0.5 * (x[km] - x[kp]);
    }
}
