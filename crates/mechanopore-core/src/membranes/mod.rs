//! Capsule membranes (physics.md §5): a ring of `Nc` beads (counter-clockwise) plus a centre bead.
//! Topology and reference state are inert data (`CapsuleModel`); the elastic terms act on them:
//!
//! ```text
//! E_s = kBT (ks/2) Σ_b ((l_b − l0)/l0)²     ring springs, bond b = k → k+1 (mod Nc)   `springs.rs`
//! E_r = kBT (kR/2) Σ_k ((d_k − R0)/R0)²     radial springs, d_k = |r_k − r_centre| [C]  `radial.rs`
//! E_A = n_A kBT (kA/2) ((A − A0)/A0)²       area of the bead polygon (shoelace) [C: n_A] `area.rs`
//! E_b = kBT k_b Σ_i (1 − cos(θ_i − θ0))      bending (beyond the paper)               `bending.rs`
//! ```
//!
//! All four are conservative: no torque and no thermostat. Coordinates are unwrapped relative to
//! the centre bead (minimum image in x), so a capsule may straddle the periodic seam. Each term's
//! file has its equations and functions; [`energy`] and [`add_forces`] add them up.
//!
//! An impermeable membrane (`Membrane::Impermeable`) also reflects every fluid particle whose
//! drift would cross a segment between two adjacent beads (`bounce.rs`). Which particle is which
//! bead is `beads.rs`.

pub mod area;
pub(crate) mod beads;
pub mod bending;
pub mod bounce;
pub mod radial;
pub mod springs;

pub use area::area;

use serde::{Deserialize, Serialize};

use crate::domain::Domain;
use crate::error::{invalid_model, Result};
use crate::ids::IdIndex;
use crate::state::State;

/// Whether fluid may cross the membrane (physics.md §5.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Membrane {
    /// The paper's bead ring: fluid passes between the beads.
    #[default]
    Permeable,
    /// Bounce-back on the segments between adjacent beads (`bounce.rs`).
    Impermeable,
}

/// One capsule: which particles form it and its elastic constants (energies × kBT).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CapsuleModel {
    /// Identifier of the centre bead.
    pub centre_id: u32,
    /// Identifiers of the membrane beads in counter-clockwise order.
    pub bead_ids: Vec<u32>,
    /// Spring rest length l0.
    pub spring_rest: f64,
    /// Radial spring rest length R0.
    pub radial_rest: f64,
    /// ks (dimensionless; the energy is kBT ks/2 Σ strain²).
    pub spring_constant: f64,
    /// kR.
    pub radial_constant: f64,
    /// kA.
    pub area_constant: f64,
    /// n_A: how many times the area term is counted (1 = one global term; 80 = eq. 11 literally).
    pub area_terms: f64,
    /// A0, the reference area.
    pub area_ref: f64,
    /// Whether bonded neighbours (k, k+1) keep the capsule–capsule conservative repulsion
    /// (physics.md §5.4: the literal reading crumples the rest shape; default false).
    pub bonded_conservative: bool,
    /// k_b, the bending constant (dimensionless; the energy is kBT k_b Σ (1 − cos(θ − θ0))).
    #[serde(default)]
    pub bending_constant: f64,
    /// Permeable (paper) or impermeable membrane.
    #[serde(default)]
    pub membrane: Membrane,
}

impl CapsuleModel {
    /// Checks the values; `field` prefix names the capsule.
    pub fn validate(&self, field: &str) -> Result<()> {
        if self.bead_ids.len() < 3 {
            return Err(invalid_model(
                format!("{field}.bead_ids"),
                "needs at least 3 beads",
            ));
        }
        for (name, v) in [
            ("spring_rest", self.spring_rest),
            ("radial_rest", self.radial_rest),
            ("area_ref", self.area_ref),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid_model(
                    format!("{field}.{name}"),
                    format!("must be > 0, got {v}"),
                ));
            }
        }
        for (name, v) in [
            ("spring_constant", self.spring_constant),
            ("radial_constant", self.radial_constant),
            ("area_constant", self.area_constant),
            ("area_terms", self.area_terms),
            ("bending_constant", self.bending_constant),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid_model(
                    format!("{field}.{name}"),
                    format!("must be >= 0, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// x coordinates unwrapped to the periodic image nearest to `cx` (the centre bead).
pub fn unwrap_x(cx: f64, xs: &[f64], lx: f64) -> Vec<f64> {
    xs.iter()
        .map(|&x| x - lx * ((x - cx) / lx).round())
        .collect()
}

/// Elastic energy of one capsule (kBT units folded in), from unwrapped coordinates.
pub fn energy(c: &CapsuleModel, kbt: f64, cx: f64, cy: f64, x: &[f64], y: &[f64]) -> f64 {
    let es = springs::strain_sum(c.spring_rest, x, y);
    let er = radial::strain_sum(c.radial_rest, cx, cy, x, y);
    0.5 * kbt
        * (c.spring_constant * es
            + c.radial_constant * er
            + c.area_terms * c.area_constant * area::strain2(c.area_ref, x, y))
        + bending::energy(kbt * c.bending_constant, x, y)
}

/// Elastic forces on the beads (fx, fy) and on the centre (returned), from unwrapped coordinates;
/// added to `fx`, `fy`. Exactly −∇E of [`energy`]. The ring and radial springs share one loop
/// over the beads: a bead's force sums its terms in that order (bond k−1, bond k, radial k),
/// which the trajectory fingerprints pin, so they are not two loops.
#[allow(clippy::too_many_arguments)]
pub fn add_forces(
    c: &CapsuleModel,
    kbt: f64,
    cx: f64,
    cy: f64,
    x: &[f64],
    y: &[f64],
    fx: &mut [f64],
    fy: &mut [f64],
) -> (f64, f64) {
    let n = x.len();
    let ks = springs::stiffness(kbt, c.spring_constant, c.spring_rest);
    let kr = radial::stiffness(kbt, c.radial_constant, c.radial_rest);
    let (mut fcx, mut fcy) = (0.0, 0.0);
    for k in 0..n {
        let k1 = (k + 1) % n;
        let (dx, dy) = (x[k1] - x[k], y[k1] - y[k]);
        let s = springs::tension(ks, c.spring_rest, dx, dy);
        fx[k] += s * dx;
        fy[k] += s * dy;
        fx[k1] -= s * dx;
        fy[k1] -= s * dy;
        let (rx, ry) = (x[k] - cx, y[k] - cy);
        let t = radial::pull(kr, c.radial_rest, rx, ry);
        fx[k] += t * rx;
        fy[k] += t * ry;
        fcx -= t * rx;
        fcy -= t * ry;
    }
    area::add_forces(c, kbt, x, y, fx, fy);
    // skipped at k_b = 0 so that the paper's model keeps its bits (adding +0.0 turns −0.0 to +0.0)
    if c.bending_constant > 0.0 {
        bending::add_forces(kbt * c.bending_constant, x, y, fx, fy);
    }
    (fcx, fcy)
}

/// Hands the elastic forces of capsule `cap` to `add(index, fx, fy)`, the beads in ring order
/// and then the centre: `c` and `beads` are the indices of its centre and ring beads in `x`,
/// `y`; the ring is unwrapped about the centre (period `lx`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn add_capsule_forces(
    cap: &CapsuleModel,
    kbt: f64,
    lx: f64,
    c: usize,
    beads: &[usize],
    x: &[f64],
    y: &[f64],
    mut add: impl FnMut(usize, f64, f64),
) {
    let (cx, cy) = (x[c], y[c]);
    let xs: Vec<f64> = beads.iter().map(|&k| x[k]).collect();
    let ys: Vec<f64> = beads.iter().map(|&k| y[k]).collect();
    let xs = unwrap_x(cx, &xs, lx);
    let (mut bfx, mut bfy) = (vec![0.0; beads.len()], vec![0.0; beads.len()]);
    let (fcx, fcy) = add_forces(cap, kbt, cx, cy, &xs, &ys, &mut bfx, &mut bfy);
    for (b, &k) in beads.iter().enumerate() {
        add(k, bfx[b], bfy[b]);
    }
    add(c, fcx, fcy);
}

/// Identifiers of the particles (other than its own ring beads) inside the ring of capsule `c`
/// (point in polygon, the ring unwrapped about its centre bead), in identifier order.
pub(crate) fn particles_inside(
    cap: &CapsuleModel,
    c: usize,
    d: Domain,
    st: &State,
    index_of_id: &IdIndex,
    beads: &beads::Beads,
) -> Vec<u32> {
    let ioi = index_of_id;
    let ci = ioi.of(cap.centre_id);
    let (cx, cy) = (st.x[ci], st.y[ci]);
    let (mut rx, mut ry) = (Vec::new(), Vec::new());
    for &id in &cap.bead_ids {
        let k = ioi.of(id);
        rx.push(cx + d.image_x(st.x[k] - cx));
        ry.push(cy + d.image_y(st.y[k] - cy));
    }
    let lo = (
        rx.iter().copied().fold(f64::INFINITY, f64::min),
        ry.iter().copied().fold(f64::INFINITY, f64::min),
    );
    let hi = (
        rx.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ry.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let mut ids: Vec<u32> = (0..st.len())
        .filter(|&i| {
            if beads.is_ring_bead_of(st.id[i], c) {
                return false;
            }
            let px = cx + d.image_x(st.x[i] - cx);
            let py = cy + d.image_y(st.y[i] - cy);
            px >= lo.0 && px <= hi.0 && py >= lo.1 && py <= hi.1 && bounce::inside(&rx, &ry, px, py)
        })
        .map(|i| st.id[i])
        .collect();
    ids.sort_unstable();
    ids
}

#[cfg(test)]
mod tests {
    use super::*;

    fn capsule(n: usize) -> CapsuleModel {
        let r0 = 12.0;
        CapsuleModel {
            centre_id: 0,
            bead_ids: (1..=n as u32).collect(),
            spring_rest: 2.0 * r0 * (std::f64::consts::PI / n as f64).sin(),
            radial_rest: r0,
            spring_constant: 800.0,
            radial_constant: 1600.0,
            area_constant: 6000.0,
            area_terms: 1.0,
            area_ref: std::f64::consts::PI * r0 * r0,
            bonded_conservative: false,
            bending_constant: 0.0,
            membrane: Membrane::Permeable,
        }
    }

    fn noisy_ring(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        (0..n)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / n as f64;
                (12.0 * t.cos() + 1.5 * rnd(), 12.0 * t.sin() + 1.5 * rnd())
            })
            .unzip()
    }

    /// T-12: the analytic area gradient matches central finite differences.
    #[test]
    fn area_gradient() {
        let (x, y) = noisy_ring(80, 3);
        let h = 1e-6;
        for k in [0, 17, 79] {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += h;
            xm[k] -= h;
            let num = (area(&xp, &y) - area(&xm, &y)) / (2.0 * h);
            let ana = 0.5 * (y[(k + 1) % 80] - y[(k + 79) % 80]);
            assert!(
                (num - ana).abs() < 1e-7 * ana.abs().max(1.0),
                "{num} vs {ana}"
            );
        }
    }

    /// T-13: forces are −∇E by finite differences, for springs, radial springs, area and bending
    /// together and for each term alone (relative 1e-7).
    #[test]
    fn forces_are_minus_gradient() {
        for (ks, kr, ka, kb) in [
            (800.0, 1600.0, 6000.0, 0.0),
            (800.0, 0.0, 0.0, 0.0),
            (0.0, 1600.0, 0.0, 0.0),
            (0.0, 0.0, 6000.0, 0.0),
            (0.0, 0.0, 0.0, 50.0),
            (800.0, 1600.0, 6000.0, 50.0),
        ] {
            let mut c = capsule(80);
            c.spring_constant = ks;
            c.radial_constant = kr;
            c.area_constant = ka;
            c.bending_constant = kb;
            let (x, y) = noisy_ring(80, 11);
            let (cx, cy) = (0.3, -0.2);
            let (mut fx, mut fy) = (vec![0.0; 80], vec![0.0; 80]);
            let (fcx, fcy) = add_forces(&c, 0.1, cx, cy, &x, &y, &mut fx, &mut fy);
            let h = 1e-5;
            for k in [0, 5, 40, 79] {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[k] += h;
                xm[k] -= h;
                let num = -(energy(&c, 0.1, cx, cy, &xp, &y) - energy(&c, 0.1, cx, cy, &xm, &y))
                    / (2.0 * h);
                assert!(
                    (num - fx[k]).abs() < 1e-7 * fx[k].abs().max(1e-3),
                    "x {k}: {num} vs {}",
                    fx[k]
                );
                let (mut yp, mut ym) = (y.clone(), y.clone());
                yp[k] += h;
                ym[k] -= h;
                let num = -(energy(&c, 0.1, cx, cy, &x, &yp) - energy(&c, 0.1, cx, cy, &x, &ym))
                    / (2.0 * h);
                assert!(
                    (num - fy[k]).abs() < 1e-7 * fy[k].abs().max(1e-3),
                    "y {k}: {num} vs {}",
                    fy[k]
                );
            }
            let num = -(energy(&c, 0.1, cx + h, cy, &x, &y) - energy(&c, 0.1, cx - h, cy, &x, &y))
                / (2.0 * h);
            assert!((num - fcx).abs() < 1e-7 * fcx.abs().max(1e-3));
            let num = -(energy(&c, 0.1, cx, cy + h, &x, &y) - energy(&c, 0.1, cx, cy - h, &x, &y))
                / (2.0 * h);
            assert!((num - fcy).abs() < 1e-7 * fcy.abs().max(1e-3));
            // internal forces sum to zero (momentum conservation)
            let sx: f64 = fx.iter().sum::<f64>() + fcx;
            let sy: f64 = fy.iter().sum::<f64>() + fcy;
            assert!(sx.abs() < 1e-9 && sy.abs() < 1e-9);
        }
    }

    /// The regular polygon of the default constants is at rest for springs, radial springs and
    /// bending (its turning angles are all θ0), and its bending energy is zero.
    #[test]
    fn rest_shape() {
        let c = capsule(80);
        let (x, y): (Vec<f64>, Vec<f64>) = (0..80)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 80.0;
                (12.0 * t.cos(), 12.0 * t.sin())
            })
            .unzip();
        let mut c2 = c.clone();
        c2.area_constant = 0.0;
        c2.bending_constant = 30.0;
        let (mut fx, mut fy) = (vec![0.0; 80], vec![0.0; 80]);
        add_forces(&c2, 0.1, 0.0, 0.0, &x, &y, &mut fx, &mut fy);
        assert!(fx.iter().chain(fy.iter()).all(|f| f.abs() < 1e-10));
        assert!(bending::energy(3.0, &x, &y).abs() < 1e-12);
        // the polygon's area is 0.103 % below the circle's (physics.md §1.1)
        assert!(((area(&x, &y) - c.area_ref) / c.area_ref + 0.00103).abs() < 1e-5);
    }
}
