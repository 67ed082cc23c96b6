//! Cheap reductions of the state: temperatures, momentum, angular momentum, pressure sums, and
//! binned fields accumulated inside the step loop. Everything else is analysis on saved frames.

use crate::state::State;

/// Instantaneous thermodynamic sums over all particles.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Thermo {
    pub step: u64,
    pub n: usize,
    /// m⟨v_x²⟩ and m⟨v_y²⟩ (kBT at equipartition), with the centre-of-mass velocity removed.
    pub kin_x: f64,
    pub kin_y: f64,
    /// I⟨ω²⟩ (kBT at equipartition).
    pub kin_rot: f64,
    /// Total momentum.
    pub px: f64,
    pub py: f64,
    /// Σ (r × m v + I ω) about the origin (meaningful without periodic images).
    pub ang_mom: f64,
    /// Σ m |v|² (absolute velocities) and Σ_pairs r_ij·F^C_ij of the last force evaluation; the
    /// virial pressure is (kinetic + virial) / (2 A) in 2D.
    pub kinetic_sum: f64,
    pub virial_sum: f64,
    /// Wall crossings (mirrored particles) since the start of the run.
    pub wall_crossings: u64,
}

pub(crate) fn thermo(st: &State, mass: f64, inertia: f64) -> Thermo {
    let n = st.len();
    let nf = n.max(1) as f64;
    let (mut px, mut py, mut l, mut k, mut r) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        px += mass * st.vx[i];
        py += mass * st.vy[i];
        l += mass * (st.x[i] * st.vy[i] - st.y[i] * st.vx[i]) + inertia * st.spin[i];
        k += mass * (st.vx[i] * st.vx[i] + st.vy[i] * st.vy[i]);
        r += inertia * st.spin[i] * st.spin[i];
    }
    let (cx, cy) = (px / (mass * nf), py / (mass * nf));
    let (mut kx, mut ky) = (0.0, 0.0);
    for i in 0..n {
        kx += mass * (st.vx[i] - cx).powi(2);
        ky += mass * (st.vy[i] - cy).powi(2);
    }
    Thermo {
        n,
        kin_x: kx / nf,
        kin_y: ky / nf,
        kin_rot: r / nf,
        px,
        py,
        ang_mom: l,
        kinetic_sum: k,
        ..Thermo::default()
    }
}

/// Sums per bin of a regular grid over the box, accumulated every `every` steps. Per bin, per
/// kind: count, Σv_x, Σv_y, Σv_x², Σv_y², Σω, Σω² (divide by `samples` and the bin area).
#[derive(Debug, Clone, PartialEq)]
pub struct Fields {
    pub nx: usize,
    pub ny: usize,
    pub n_kinds: usize,
    pub every: u64,
    pub samples: u64,
    /// Layout: [kind][quantity][ix * ny + iy], quantity in the order listed above.
    pub sums: Vec<f64>,
}

pub const FIELD_QUANTITIES: [&str; 7] = ["count", "vx", "vy", "vx2", "vy2", "spin", "spin2"];

impl Fields {
    pub fn new(nx: usize, ny: usize, n_kinds: usize, every: u64) -> Fields {
        Fields {
            nx,
            ny,
            n_kinds,
            every,
            samples: 0,
            sums: vec![0.0; n_kinds * 7 * nx * ny],
        }
    }

    pub(crate) fn accumulate(&mut self, st: &State, lx: f64, ly: f64) {
        let nb = self.nx * self.ny;
        let (sx, sy) = (self.nx as f64 / lx, self.ny as f64 / ly);
        for i in 0..st.len() {
            let ix = ((st.x[i] * sx) as isize).clamp(0, self.nx as isize - 1) as usize;
            let iy = ((st.y[i] * sy) as isize).clamp(0, self.ny as isize - 1) as usize;
            let base = st.kind[i] as usize * 7 * nb + ix * self.ny + iy;
            let (vx, vy, w) = (st.vx[i], st.vy[i], st.spin[i]);
            for (q, v) in [1.0, vx, vy, vx * vx, vy * vy, w, w * w]
                .into_iter()
                .enumerate()
            {
                self.sums[base + q * nb] += v;
            }
        }
        self.samples += 1;
    }

    /// Restores sums saved from an earlier run (resume), so the accumulation continues in the same
    /// order as an uninterrupted run.
    pub fn restore(&mut self, sums: &[f64], samples: u64) -> bool {
        if sums.len() != self.sums.len() {
            return false;
        }
        self.sums.copy_from_slice(sums);
        self.samples = samples;
        true
    }

    pub fn reset(&mut self) {
        self.samples = 0;
        self.sums.iter_mut().for_each(|v| *v = 0.0);
    }
}
