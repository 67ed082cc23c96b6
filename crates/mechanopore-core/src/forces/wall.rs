//! The wall force (physics.md §4.3): one imaginary fluid particle per polyline, at the
//! particle's nearest wall point, moving with the polyline, without spin (the kernel's
//! equations are on [`wall_force`]); `WallCtx` adds it and the body force to each particle.
//!
//! Γ = 1 − h/rc with h the distance to the wall point; `wall.lateral_weight = "double"` counts Γ²
//! twice (Γ⁴, the literal reading; decision 6). The noise of (particle, polyline) is
//! `rng::wall_noise`. The geometry (nearest points, sides) is `walls/`. A particle in a far
//! quiet cell (`Walls::quiet`: no wall within the cutoff of any point of the cell) gets no wall
//! term from the search; the drift flags those (`far`), `add_forces` skips them, and the kick
//! adds their body force (`Kick::with_body`; the same bits, `far_flags_change_no_bit`). The
//! others are searched one by one, and their contacts (a polyline within the cutoff) are turned
//! into forces in batches (`Contacts`): first the noise of the batch, then the forces, so that
//! the chains of different particles overlap.

use super::PairForce;
use crate::model::{LateralWeight, Model};
use crate::neighbors::work::{ForcePtrs, Work};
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

/// A particle as the wall force sees it: (dx, dy) = r_i − r_w, from its nearest wall point, of
/// length h (0 < h < rc), its velocity relative to the wall, and its spin.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WallContact {
    pub dx: f64,
    pub dy: f64,
    pub h: f64,
    pub vx: f64,
    pub vy: f64,
    pub spin: f64,
}

/// Force and torque on a particle (`c`) from the imaginary wall particle at its nearest wall
/// point; the wall point moves with the wall and has no spin.
///
/// ```text
/// F^C  = a Γ e,   F∥ = −γ∥ Γ² (e·u) e,   F⊥ = −γ⊥_fw (u − (e·u) e),  γ⊥_fw = α Γ² γ⊥ (single)
/// F^S  = (1/√Δt) [σ∥ Γ ξ1 e + √(2 kBT γ⊥_fw) ξ2 e⊥],   τ = −½ r_iw × F,  u = v_i + (ω_i/2)(r_y, −r_x)
/// ```
#[inline(always)]
pub fn wall_force(p: &WallParams, c: &WallContact, xi1: f64, xi2: f64) -> PairForce {
    let WallContact {
        dx,
        dy,
        h,
        vx,
        vy,
        spin,
    } = *c;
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

/// The length of the run of non-zero flags (0 or 1 each) that starts `f`: eight flags a
/// word (a far run of the paper channel is a column's middle, about a hundred particles),
/// the zero flags found by their bits (the byte-by-byte loop was a tenth of the wall pass).
#[inline(always)]
fn flagged_run(f: &[u8]) -> usize {
    let mut n = 0;
    while n + 8 <= f.len() {
        let w = u64::from_le_bytes(f[n..n + 8].try_into().expect("eight flags"));
        // bit 8 q + 0 set where flag q is 0 (flags are 0 or 1)
        let zeros = !w & 0x0101_0101_0101_0101;
        if zeros != 0 {
            return n + (zeros.trailing_zeros() / 8) as usize;
        }
        n += 8;
    }
    n + f[n..].iter().take_while(|&&g| g != 0).count()
}

/// Contacts a batch of the wall pass holds at least (a particle has at most one per
/// polyline, so a batch holds the polylines' count where that is more).
const CONTACTS: usize = 64;

/// A wall contact found by the search and not yet turned into a force: the particle, its
/// identifier, the polyline, and the particle as the wall force sees it.
#[derive(Clone, Copy, Default)]
struct Contact {
    k: u32,
    id: u32,
    polyline: u32,
    at: WallContact,
}

/// A batch of contacts (the first `n` held), and their noise.
struct Contacts {
    n: usize,
    c: Vec<Contact>,
    xi: Vec<(f64, f64)>,
}

impl Contacts {
    /// An empty batch of room for `room` contacts.
    fn new(room: usize) -> Contacts {
        Contacts {
            n: 0,
            c: vec![Contact::default(); room],
            xi: vec![(0.0, 0.0); room],
        }
    }

    fn room(&self) -> usize {
        self.c.len()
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
    /// them, and it is left to the kick, which adds it as `Slot::add` would
    /// (`Kick::with_body`): a pass over nine in ten slots less. Without `far` (or without
    /// walls) every particle's term is added here; a step in a box without walls does not call
    /// this pass at all, and its kick adds every particle's body force
    /// (`Kick::with_body_everywhere`).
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
            let mut batch = Contacts::new(CONTACTS.max(self.walls.n_polylines));
            let range = chunk(c, n);
            if !self.has_walls {
                // SAFETY: chunks are disjoint ranges of k; the pair phases are finished.
                let f = unsafe { out.f.slice(range) };
                let (bx, by) = (self.bf[0], self.bf[1]);
                f.iter_mut().for_each(|s| s.add([bx, by, 0.0]));
                return v;
            }
            let mut k = range.start;
            while k < range.end {
                // a run of flagged particles (cell order keeps them together): their term is
                // the body force alone, which the kick adds (`Kick::with_body`)
                let run = far.map_or(0, |f| flagged_run(&f[k..range.end]));
                if run > 0 {
                    k += run;
                    continue;
                }
                self.search(st, work, k, &mut batch, &out, &mut v);
                k += 1;
            }
            self.finish(&mut batch, &out, &mut v);
            v
        });
        wall_virial.iter().sum::<f64>()
    }

    /// The wall search of particle k (position and id from `st`, predicted velocity from
    /// `work`): each polyline's nearest point within the wall cutoff becomes a contact of the
    /// batch, whose forces `finish` adds later; a particle without one gets the body force now
    /// (what its sum would be: + 0.0 to the torque). Finishes the batch first when the
    /// particle's contacts might not fit.
    #[inline(always)]
    fn search(
        &self,
        st: &State,
        work: &Work,
        k: usize,
        b: &mut Contacts,
        out: &ForcePtrs,
        virial: &mut f64,
    ) {
        if b.n + self.walls.n_polylines > b.room() {
            self.finish(b, out, virial);
        }
        let (px, py) = (st.x[k], st.y[k]);
        let first = b.n;
        self.walls.for_each_nearest(px, py, |near| {
            let h = near.signed;
            if h > 0.0 && h < self.wall.r_cut {
                let u = self.velocity[near.polyline as usize];
                // relative to the wall (x − 0 = x bitwise, so walls at rest keep their bits)
                b.c[b.n] = Contact {
                    k: k as u32,
                    id: st.id[k],
                    polyline: near.polyline,
                    at: WallContact {
                        dx: px - near.wx,
                        dy: py - near.wy,
                        h,
                        vx: work.vx(k) - u[0],
                        vy: work.vy(k) - u[1],
                        spin: work.spin(k),
                    },
                };
                b.n += 1;
            }
        });
        if b.n == first {
            // SAFETY: k lies in this task's chunk (`add_forces`); the pair phases are finished.
            unsafe { (*out.f.at(k)).add([self.bf[0], self.bf[1], 0.0]) };
        }
    }

    /// The noise and forces of the batch's contacts, added to their particles' slots: per
    /// particle the body force plus its contacts in polyline order, r·F^C to `virial` in the
    /// same order; empties the batch. The noise of all contacts comes first, in one loop, so
    /// that the Philox chains of different contacts overlap (in the search loop each waited
    /// on the geometry before it).
    fn finish(&self, b: &mut Contacts, out: &ForcePtrs, virial: &mut f64) {
        let n = b.n;
        let (cs, xi) = (&b.c[..n], &mut b.xi[..n]);
        for (c, xi) in cs.iter().zip(xi.iter_mut()) {
            *xi = rng::wall_noise(self.seed, self.noise, self.step, c.id, c.polyline);
        }
        let mut q = 0;
        while q < n {
            let k = cs[q].k;
            let (mut fx, mut fy, mut tq) = (self.bf[0], self.bf[1], 0.0);
            while q < n && cs[q].k == k {
                let (c, (xi1, xi2)) = (&cs[q], xi[q]);
                let f = wall_force(&self.wall, &c.at, xi1, xi2);
                fx += f.fx;
                fy += f.fy;
                tq += f.torque;
                *virial += f.virial;
                q += 1;
            }
            // SAFETY: k lies in this task's chunk (`add_forces`); the pair phases are finished.
            unsafe { (*out.f.at(k as usize)).add([fx, fy, tq]) };
        }
        b.n = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The near-wall flags: on a random state in a constriction (slanted walls, particles
    /// anywhere in the box), a particle flagged far (its quiet cell is far, as the drift
    /// records it) is farther than the wall cutoff from every polyline and gets exactly the body
    /// force from the full search; every fluid particle farther than the cutoff plus a quiet
    /// cell's diagonal is flagged; the forces and the virial with the flags, the flagged ones'
    /// body force added as the kick adds it, are bitwise those without.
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
                work.v[k].0[q] = rnd() - 0.5;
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
            let (a, mut b) = (work.f[k].0, with.f[k]);
            if far[k] != 0 {
                // left to the kick, which adds the body force as `Slot::add` does
                assert_eq!(b.0, [0.0; 4]);
                b.add([0.06, -0.01, 0.0]);
            }
            assert_eq!(a.map(f64::to_bits), b.0.map(f64::to_bits));
            if far[k] != 0 {
                assert_eq!(a, [0.06, -0.01, 0.0, 0.0]);
                let d = walls.signed_distances(300.0, st.x[k], st.y[k]);
                assert!(d.iter().all(|d| d.abs() > model.wall.r_cut), "{k}: {d:?}");
            }
        }
    }

    /// A wall particle at rest: pushes away, damps tangential motion, single vs double weight.
    /// The batched wall pass is, bit for bit, the body force plus each polyline's contact in
    /// polyline order, particle by particle, with the virial summed in that order: here with
    /// 80 pillars (more polylines than a batch's 64 contacts), particles touching up to a dozen
    /// of them.
    #[test]
    fn the_batches_add_what_each_particle_s_search_gives() {
        use crate::model::{FluidSide, PolylineModel};
        // 0.4 × 0.4 squares, counter-clockwise (inside on the left: the fluid on the right)
        let mut polylines = Vec::new();
        for a in 0..8 {
            for b in 0..10 {
                let (x0, y0) = (20.0 + 0.8 * a as f64, 10.0 + 0.8 * b as f64);
                polylines.push(PolylineModel {
                    points: vec![
                        [x0, y0],
                        [x0 + 0.4, y0],
                        [x0 + 0.4, y0 + 0.4],
                        [x0, y0 + 0.4],
                    ],
                    fluid_side: FluidSide::Right,
                    closed: true,
                    velocity: [0.0, 0.0],
                });
            }
        }
        let model = Model {
            seed: 3,
            body_force: [0.06, 0.0],
            ..Model::paper_fluid(60.0, 30.0, true, polylines)
        };
        let grid = crate::neighbors::cells::Grid::new(&model);
        let walls = Walls::of_model(&model, grid.ncx, grid.ncy);
        assert_eq!(walls.n_polylines, 80);
        let mut rnd = crate::testing::uniform(17);
        let n = 6000;
        let (mut st, mut work) = (State::default(), Work::default());
        work.resize(n);
        for k in 0..n {
            st.x.push(17.0 + rnd() * 14.0);
            st.y.push(7.0 + rnd() * 16.0);
            st.id.push(k as u32);
            for q in 0..3 {
                work.v[k].0[q] = rnd() - 0.5;
            }
        }
        let wc = WallCtx::new(&walls, WallParams::of(&model), &model, 11);
        let mut want = vec![[0.0f64; 4]; n];
        // the virial summed chunk by chunk, then the chunks' sums, as `add_forces` does
        let mut chunk_virials = vec![0.0; chunks(n)];
        let mut most = 0;
        for (k, w) in want.iter_mut().enumerate() {
            let virial = &mut chunk_virials[k / crate::parallel::CHUNK];
            let (px, py) = (st.x[k], st.y[k]);
            let (mut fx, mut fy, mut tq, mut m) = (0.06, 0.0, 0.0, 0);
            walls.for_each_nearest(px, py, |near| {
                let h = near.signed;
                if h > 0.0 && h < wc.wall.r_cut {
                    let (xi1, xi2) = rng::wall_noise(3, model.noise, 11, st.id[k], near.polyline);
                    let at = WallContact {
                        dx: px - near.wx,
                        dy: py - near.wy,
                        h,
                        vx: work.vx(k),
                        vy: work.vy(k),
                        spin: work.spin(k),
                    };
                    let f = wall_force(&wc.wall, &at, xi1, xi2);
                    (fx, fy, tq) = (fx + f.fx, fy + f.fy, tq + f.torque);
                    *virial += f.virial;
                    m += 1;
                }
            });
            most = most.max(m);
            *w = [fx, fy, tq, 0.0];
        }
        assert!(most >= 8, "at most {most} contacts a particle");
        let pool = Pool::new(1).unwrap();
        let v = wc.add_forces(&pool, &st, &mut work, None);
        assert!(chunk_virials.len() > 1);
        assert_eq!(v.to_bits(), chunk_virials.iter().sum::<f64>().to_bits());
        for k in 0..n {
            assert_eq!(
                work.f[k].0.map(f64::to_bits),
                want[k].map(f64::to_bits),
                "{k}"
            );
        }
    }

    /// `flagged_run` is the length of the leading run of ones, at every length and start.
    #[test]
    fn flagged_runs_are_counted_as_one_at_a_time() {
        let mut rnd = crate::testing::uniform(5);
        for len in 0..40 {
            for _ in 0..50 {
                let f: Vec<u8> = (0..len).map(|_| (rnd() < 0.8) as u8).collect();
                let want = f.iter().take_while(|&&g| g != 0).count();
                assert_eq!(flagged_run(&f), want, "{f:?}");
            }
            let ones = vec![1u8; len];
            assert_eq!(flagged_run(&ones), len);
        }
    }

    #[test]
    fn wall_kernel() {
        let single = WallParams::new(50.0, 45.0, 45.0, 1.0, 1.0, false, 0.1, 0.005);
        let double = WallParams {
            double_weight: true,
            ..single
        };
        let c = WallContact {
            dx: 0.0,
            dy: 0.5,
            h: 0.5,
            vx: 1.0,
            vy: 0.0,
            spin: 0.0,
        };
        let f = wall_force(&single, &c, 0.0, 0.0);
        assert!((f.fy - 25.0).abs() < 1e-12);
        assert!((f.fx + 45.0 * 0.25).abs() < 1e-12);
        let fd = wall_force(&double, &c, 0.0, 0.0);
        assert!((fd.fx + 45.0 * 0.0625).abs() < 1e-12);
    }
}
