//! The wall force (physics.md §4.3): one imaginary fluid particle per polyline, at the
//! particle's nearest wall point, moving with the polyline, without spin (the kernel's
//! equations are on [`wall_force`]); `WallCtx` adds it and the body force to each particle.
//!
//! Γ = 1 − h/rc with h the distance to the wall point; `wall.lateral_weight = "double"` counts Γ²
//! twice (Γ⁴, the literal reading; decision 6). The noise of (particle, polyline) is
//! `rng::wall_noise`. The geometry (nearest points, sides) is `walls/`. A particle in a far
//! quiet cell (`Walls::quiet`: no wall within the cutoff of any point of the cell) gets no wall
//! term from the search; the drift flags those (`far`), and `add_forces` gives them the body force without searching (the same bits,
//! `far_flags_change_no_bit`).

use super::PairForce;
use crate::model::{LateralWeight, Model};
use crate::neighbors::work::Work;
use crate::parallel::{chunk, chunks, Pool};
use crate::rng::{self, Noise};
use crate::state::State;
use crate::walls::Walls;

/// Wall (imaginary fluid particle) parameters, physics.md §4.3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallParams {
    pub a: f64,
    pub gamma_par: f64,
    pub sigma_par_dt: f64,
    /// α γ⊥ (the lateral friction is this × Γ² or × Γ⁴).
    pub alpha_gamma_perp: f64,
    pub two_kbt: f64,
    pub inv_sqrt_dt: f64,
    pub r_cut: f64,
    pub inv_r_cut: f64,
    pub double_weight: bool,
}

impl WallParams {
    /// The wall parameters of a model (σ/√Δt from its Δt).
    pub fn of(model: &Model) -> WallParams {
        let w = &model.wall;
        WallParams::new(
            w.a,
            w.gamma_par,
            w.gamma_perp,
            w.alpha,
            w.r_cut,
            w.lateral_weight == LateralWeight::Double,
            model.kbt,
            model.dt,
        )
    }

    #[allow(clippy::too_many_arguments)]
    pub fn new(
        a: f64,
        gamma_par: f64,
        gamma_perp: f64,
        alpha: f64,
        r_cut: f64,
        double_weight: bool,
        kbt: f64,
        dt: f64,
    ) -> Self {
        let inv_sqrt_dt = 1.0 / dt.sqrt();
        WallParams {
            a,
            gamma_par,
            sigma_par_dt: (2.0 * kbt * gamma_par).sqrt() * inv_sqrt_dt,
            alpha_gamma_perp: alpha * gamma_perp,
            two_kbt: 2.0 * kbt,
            inv_sqrt_dt,
            r_cut,
            inv_r_cut: 1.0 / r_cut,
            double_weight,
        }
    }
}

/// Force and torque on a particle from the imaginary wall particle at its nearest wall point.
/// (dx, dy) = r_i − r_w with length h, 0 < h < rc; the wall point is at rest with no spin.
///
/// ```text
/// F^C  = a Γ e,   F∥ = −γ∥ Γ² (e·u) e,   F⊥ = −γ⊥_fw (u − (e·u) e),  γ⊥_fw = α Γ² γ⊥ (single)
/// F^S  = (1/√Δt) [σ∥ Γ ξ1 e + √(2 kBT γ⊥_fw) ξ2 e⊥],   τ = −½ r_iw × F,  u = v_i + (ω_i/2)(r_y, −r_x)
/// ```
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn wall_force(
    p: &WallParams,
    dx: f64,
    dy: f64,
    h: f64,
    vx: f64,
    vy: f64,
    spin: f64,
    xi1: f64,
    xi2: f64,
) -> PairForce {
    let inv_h = 1.0 / h;
    let (ex, ey) = (dx * inv_h, dy * inv_h);
    let g = 1.0 - h * p.inv_r_cut;
    let g2 = g * g;
    let wbar = 0.5 * spin;
    let ux = vx + wbar * dy;
    let uy = vy - wbar * dx;
    let eu = ex * ux + ey * uy;
    let fc = p.a * g;
    let central = fc - g2 * p.gamma_par * eu + g * p.sigma_par_dt * xi1;
    let weight = if p.double_weight { g2 * g2 } else { g2 };
    let gperp = p.alpha_gamma_perp * weight;
    let s = (p.two_kbt * gperp).sqrt() * p.inv_sqrt_dt * xi2;
    let (upx, upy) = (ux - eu * ex, uy - eu * ey);
    let tx = -gperp * upx - s * ey;
    let ty = -gperp * upy + s * ex;
    PairForce {
        fx: central * ex + tx,
        fy: central * ey + ty,
        torque: -0.5 * (dx * ty - dy * tx),
        virial: h * fc,
    }
}

/// The wall and body forces on one working particle.
pub(crate) struct WallCtx<'a> {
    walls: &'a Walls,
    wall: WallParams,
    /// Velocity of each polyline (its imaginary particles move with it).
    velocity: Vec<[f64; 2]>,
    has_walls: bool,
    bf: [f64; 2],
    seed: u32,
    step: u64,
    noise: Noise,
}

impl<'a> WallCtx<'a> {
    pub(crate) fn new(walls: &'a Walls, wall: WallParams, model: &Model, step: u64) -> Self {
        WallCtx {
            walls,
            wall,
            velocity: model.polylines.iter().map(|p| p.velocity).collect(),
            has_walls: !model.polylines.is_empty(),
            bf: model.body_force,
            seed: model.seed,
            step,
            noise: model.noise,
        }
    }

    /// Adds the wall and body force of every particle to its force in `work`, in parallel
    /// chunks (after the pair loops); returns Σ r·F^C, summed in chunk order. `far`, where
    /// given, flags (1) the particles in a far quiet cell (`Walls::is_far` of their position,
    /// as the drift records it): their term is the body force alone, what the search would give
    /// them, without the search.
    pub(crate) fn add_forces(
        &self,
        pool: &Pool,
        st: &State,
        work: &mut Work,
        far: Option<&[u8]>,
    ) -> f64 {
        let n = work.len();
        let out = work.force_ptrs();
        let work = &*work;
        let far = far.filter(|f| f.len() == n && self.has_walls);
        let wall_virial: Vec<f64> = pool.map(chunks(n), |c| {
            let mut v = 0.0;
            let range = chunk(c, n);
            let mut k = range.start;
            while k < range.end {
                // a run of flagged particles (cell order keeps them together): the body force
                // alone, added as one loop over slices, which the compiler vectorises (the same
                // additions, bit for bit; + 0.0 to the torque as the search's sum gives it)
                let run = far.map_or(0, |f| {
                    f[k..range.end].iter().take_while(|&&g| g != 0).count()
                });
                if run > 0 {
                    // SAFETY: chunks are disjoint ranges of k; pair phases are finished; the run
                    // lies within this chunk.
                    let f = unsafe { out.f.slice(k..k + run) };
                    let (bx, by) = (self.bf[0], self.bf[1]);
                    f.iter_mut().for_each(|s| s.add([bx, by, 0.0]));
                    k += run;
                    continue;
                }
                let (fx, fy, tq) = self.force(st, work, k, &mut v);
                // SAFETY: as above.
                unsafe { (*out.f.at(k)).add([fx, fy, tq]) };
                k += 1;
            }
            v
        });
        wall_virial.iter().sum::<f64>()
    }

    /// (fx, fy, torque) on particle k (position and id from `st`, predicted velocity from `work`): the body force plus one imaginary-particle force
    /// per polyline within the wall cutoff; adds r·F^C of each to `virial`, in polyline order.
    #[inline(always)]
    fn force(&self, st: &State, work: &Work, k: usize, virial: &mut f64) -> (f64, f64, f64) {
        let (mut fx, mut fy, mut tq) = (self.bf[0], self.bf[1], 0.0);
        if self.has_walls {
            let (px, py) = (st.x[k], st.y[k]);
            let (wall, step) = (&self.wall, self.step);
            self.walls.for_each_nearest(px, py, |near| {
                let h = near.signed;
                if h > 0.0 && h < wall.r_cut {
                    let (xi1, xi2) =
                        rng::wall_noise(self.seed, self.noise, step, st.id[k], near.polyline);
                    // relative to the wall (x − 0 = x bitwise, so walls at rest keep their bits)
                    let u = self.velocity[near.polyline as usize];
                    let f = wall_force(
                        wall,
                        px - near.wx,
                        py - near.wy,
                        h,
                        work.vx(k) - u[0],
                        work.vy(k) - u[1],
                        work.spin(k),
                        xi1,
                        xi2,
                    );
                    fx += f.fx;
                    fy += f.fy;
                    tq += f.torque;
                    *virial += f.virial;
                }
            });
        }
        (fx, fy, tq)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The near-wall flags: on a random state in a constriction (slanted walls, particles
    /// anywhere in the box), a particle flagged far (its quiet cell is far, as the drift
    /// records it) is farther than the wall cutoff from every polyline and gets exactly the body
    /// force from the full search; every fluid particle farther than the cutoff plus a quiet
    /// cell's diagonal is flagged; the forces and the virial with the flags are bitwise those
    /// without.
    #[test]
    fn far_flags_change_no_bit() {
        let polylines = crate::testing::paper_constriction();
        let model = Model {
            seed: 7,
            body_force: [0.06, -0.01],
            ..Model::paper_fluid(300.0, 40.0, false, polylines)
        };
        let grid = crate::neighbors::cells::Grid::new(&model);
        let walls = Walls::of_model(&model, grid.ncx, grid.ncy);
        let mut rnd = crate::testing::uniform(99);
        let n = 20000;
        let mut st = State::default();
        let mut work = Work::default();
        work.resize(n);
        for k in 0..n {
            st.x.push(rnd() * 300.0);
            st.y.push(rnd() * 40.0);
            st.id.push(k as u32);
            for q in 0..3 {
                work.v[3 * k + q] = rnd() - 0.5;
            }
        }
        let far: Vec<u8> = (0..n)
            .map(|k| walls.is_far(st.x[k], st.y[k]) as u8)
            .collect();
        let flagged = far.iter().filter(|&&f| f != 0).count();
        assert!(
            flagged > n / 2 && flagged < n,
            "{flagged} of {n} flagged far"
        );
        // the flags reach to the cutoff plus a quiet cell's diagonal: every fluid particle
        // beyond that is flagged
        let (qx, qy, _, _) = walls.quiet_grid();
        let reach_far = model.wall.r_cut + (qx * qx + qy * qy).sqrt() + 1e-6;
        for k in 0..n {
            let d = walls.signed_distances(300.0, st.x[k], st.y[k]);
            if d.iter().all(|&d| d > reach_far) {
                assert!(far[k] != 0, "{k} at {d:?} not flagged far");
            }
        }
        let wc = WallCtx::new(&walls, WallParams::of(&model), &model, 3);
        let pool = Pool::new(1).unwrap();
        let mut with = work.clone();
        let v0 = wc.add_forces(&pool, &st, &mut work, None);
        let v1 = wc.add_forces(&pool, &st, &mut with, Some(&far));
        assert_eq!(v0.to_bits(), v1.to_bits());
        for k in 0..n {
            let (a, b) = (work.f[k].0, with.f[k].0);
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
            if far[k] != 0 {
                assert_eq!(a, [0.06, -0.01, 0.0, 0.0]);
                let d = walls.signed_distances(300.0, st.x[k], st.y[k]);
                assert!(d.iter().all(|d| d.abs() > model.wall.r_cut), "{k}: {d:?}");
            }
        }
    }

    /// A wall particle at rest: pushes away, damps tangential motion, single vs double weight.
    #[test]
    fn wall_kernel() {
        let single = WallParams::new(50.0, 45.0, 45.0, 1.0, 1.0, false, 0.1, 0.005);
        let double = WallParams {
            double_weight: true,
            ..single
        };
        let f = wall_force(&single, 0.0, 0.5, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0);
        assert!((f.fy - 25.0).abs() < 1e-12);
        assert!((f.fx + 45.0 * 0.25).abs() < 1e-12);
        let fd = wall_force(&double, 0.0, 0.5, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0);
        assert!((fd.fx + 45.0 * 0.0625).abs() < 1e-12);
    }
}
