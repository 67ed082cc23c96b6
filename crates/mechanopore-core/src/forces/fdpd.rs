//! The FDPD pair force (Pan, Pivkin & Karniadakis 2008 as restated by Rajkamal & Vedantam, eqs. 3–9,
//! reduced to 2D in physics.md §2.2–2.4). With r_ij = r_i − r_j, r = |r_ij|, e = r_ij/r,
//! Γ = 1 − r/rc, ω̄ = (ω_i + ω_j)/2 and the contact velocity u = v_ij + ω̄ (r_y, −r_x):
//!
//! ```text
//! F^C       = a Γ e
//! F^T + F^R = −Γ² [γ∥ (e·u) e + γ⊥ (u − (e·u) e)]
//! F^S       = (Γ/√Δt) [σ∥ ξ1 e + σ⊥ ξ2 e⊥],    e⊥ = (−e_y, e_x),  σ² = 2 kBT γ
//! τ_ij      = −½ r_ij × F_ij   on both i and j (physics.md §2.3: the paper's +½ anti-damps)
//! ```
//!
//! F_ji = −F_ij exactly: every term flips sign under i ↔ j while Γ, ξ1, ξ2 do not.

use super::PairForce;
use crate::model::Model;

/// Pre-computed parameters of one kind pair. Dimensions: `a` force; `gamma_*` force·time/length;
/// `sigma_*_dt` = σ/√Δt, force; `r_cut` length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairParams {
    pub a: f64,
    pub gamma_par: f64,
    pub gamma_perp: f64,
    pub sigma_par_dt: f64,
    pub sigma_perp_dt: f64,
    pub r_cut: f64,
    pub inv_r_cut: f64,
}

impl PairParams {
    /// Parameters with σ from the fluctuation–dissipation theorem σ² = 2 kBT γ.
    pub fn new(a: f64, gamma_par: f64, gamma_perp: f64, r_cut: f64, kbt: f64, dt: f64) -> Self {
        let inv_sqrt_dt = 1.0 / dt.sqrt();
        PairParams {
            a,
            gamma_par,
            gamma_perp,
            sigma_par_dt: (2.0 * kbt * gamma_par).sqrt() * inv_sqrt_dt,
            sigma_perp_dt: (2.0 * kbt * gamma_perp).sqrt() * inv_sqrt_dt,
            r_cut,
            inv_r_cut: 1.0 / r_cut,
        }
    }

    /// The table of every kind pair, `nk × nk`, row-major (kind pairs the model does not name
    /// never interact: a = γ = 0).
    pub fn table(model: &Model) -> Vec<PairParams> {
        let nk = model.kinds.len();
        let mut t = vec![PairParams::new(0.0, 0.0, 0.0, 1.0, model.kbt, model.dt); nk * nk];
        for p in &model.pairs {
            let (a, b) = (
                model.kind_index(&p.kind_a).unwrap(),
                model.kind_index(&p.kind_b).unwrap(),
            );
            let pp = PairParams::new(p.a, p.gamma_par, p.gamma_perp, p.r_cut, model.kbt, model.dt);
            t[a * nk + b] = pp;
            t[b * nk + a] = pp;
        }
        t
    }
}

/// The FDPD pair kernel. `TRANSVERSE = false` drops the γ⊥ friction, the transverse noise and the
/// torque (standard Groot–Warren DPD, used when every γ⊥ is 0). The caller guarantees 0 < r < rc.
/// `conservative` = 0 or 1 scales F^C (bonded membrane neighbours, physics.md §5.4).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn fdpd_pair<const TRANSVERSE: bool>(
    p: &PairParams,
    dx: f64,
    dy: f64,
    r: f64,
    dvx: f64,
    dvy: f64,
    wbar: f64,
    xi1: f64,
    xi2: f64,
    conservative: f64,
) -> PairForce {
    let inv_r = 1.0 / r;
    let (ex, ey) = (dx * inv_r, dy * inv_r);
    let g = 1.0 - r * p.inv_r_cut;
    let g2 = g * g;
    let fc = conservative * p.a * g;
    let eu = ex * dvx + ey * dvy;
    let central = fc - g2 * p.gamma_par * eu + g * p.sigma_par_dt * xi1;
    let mut fx = central * ex;
    let mut fy = central * ey;
    let mut torque = 0.0;
    if TRANSVERSE {
        let ux = dvx + wbar * dy;
        let uy = dvy - wbar * dx;
        let (upx, upy) = (ux - eu * ex, uy - eu * ey);
        let s = g * p.sigma_perp_dt * xi2;
        let tx = -g2 * p.gamma_perp * upx - s * ey;
        let ty = -g2 * p.gamma_perp * upy + s * ex;
        fx += tx;
        fy += ty;
        torque = -0.5 * (dx * ty - dy * tx);
    }
    PairForce {
        fx,
        fy,
        torque,
        virial: r * fc,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> PairParams {
        PairParams::new(50.0, 45.0, 45.0, 1.0, 0.1, 0.005)
    }

    /// T-01: F_ji = −F_ij and τ_ij = τ_ji for random pair states, all terms on.
    #[test]
    fn antisymmetry() {
        let p = params();
        let mut s = 7u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..1000 {
            let (dx, dy) = (rnd(), rnd());
            let r = (dx * dx + dy * dy).sqrt();
            if !(1e-3..1.0).contains(&r) {
                continue;
            }
            let (vi, vj) = ([rnd(), rnd()], [rnd(), rnd()]);
            let (wi, wj) = (rnd() * 4.0, rnd() * 4.0);
            let (x1, x2) = (rnd() * 3.0, rnd() * 3.0);
            let wbar = 0.5 * (wi + wj);
            let fij = fdpd_pair::<true>(
                &p,
                dx,
                dy,
                r,
                vi[0] - vj[0],
                vi[1] - vj[1],
                wbar,
                x1,
                x2,
                1.0,
            );
            let fji = fdpd_pair::<true>(
                &p,
                -dx,
                -dy,
                r,
                vj[0] - vi[0],
                vj[1] - vi[1],
                wbar,
                x1,
                x2,
                1.0,
            );
            let scale = fij.fx.abs().max(fij.fy.abs()).max(1.0);
            assert!((fij.fx + fji.fx).abs() <= 1e-12 * scale);
            assert!((fij.fy + fji.fy).abs() <= 1e-12 * scale);
            assert!((fij.torque - fji.torque).abs() <= 1e-12 * scale);
        }
    }

    /// T-04: two co-rotating particles at rest, no noise: I dω/dt = −½ γ⊥ Γ² r² ω0 on each, and
    /// F_i = −γ⊥ Γ² ω0 (r_y, −r_x) (physics.md §8.4).
    #[test]
    fn torque_sign_damps_spin() {
        let p = params();
        let (dx, dy, w0) = (0.3, 0.4, 2.0);
        let r = 0.5;
        let f = fdpd_pair::<true>(&p, dx, dy, r, 0.0, 0.0, w0, 0.0, 0.0, 0.0);
        let g2 = 0.25;
        let expect_torque = -0.5 * 45.0 * g2 * r * r * w0;
        assert!((f.torque - expect_torque).abs() < 1e-10);
        assert!((f.fx - (-45.0 * g2 * w0 * dy)).abs() < 1e-10);
        assert!((f.fy - (45.0 * g2 * w0 * dx)).abs() < 1e-10);
        // counter-rotating (gear rolling): no rotational force
        let f = fdpd_pair::<true>(&p, dx, dy, r, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert_eq!((f.fx, f.fy, f.torque), (0.0, 0.0, 0.0));
    }

    /// The conservative part is −dU/dr of U = a rc Γ²/2, by central finite differences.
    #[test]
    fn conservative_is_gradient() {
        let p = params();
        let u = |r: f64| 0.5 * 50.0 * (1.0 - r).powi(2);
        for r in [0.1, 0.3, 0.55, 0.9] {
            let h = 1e-6;
            let numeric = -(u(r + h) - u(r - h)) / (2.0 * h);
            let f = fdpd_pair::<true>(&p, r, 0.0, r, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
            assert!((f.fx - numeric).abs() < 1e-7 * numeric.abs().max(1.0));
        }
    }

    /// Dissipation never adds energy: power F·u ≤ 0 without noise.
    #[test]
    fn dissipation_is_dissipative() {
        let p = params();
        for k in 0..200 {
            let a = k as f64 * 0.1;
            let (dx, dy) = (0.6 * a.cos(), 0.6 * a.sin());
            let (dvx, dvy, wbar) = ((a * 1.3).sin(), (a * 0.7).cos(), (a * 2.1).sin());
            let f = fdpd_pair::<true>(&p, dx, dy, 0.6, dvx, dvy, wbar, 0.0, 0.0, 0.0);
            let ux = dvx + wbar * dy;
            let uy = dvy - wbar * dx;
            assert!(f.fx * ux + f.fy * uy <= 1e-14);
        }
    }
}
