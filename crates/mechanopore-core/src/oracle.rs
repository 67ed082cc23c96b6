//! The test oracle: the forces of the engine by the plainest loops, for the tests to compare the
//! engine with (`tests/engine.rs::cell_list_equals_brute_force`, `tests/capsule.rs`). Every pair
//! by an O(N²) search with the minimum image, every polyline's imaginary particle, the body
//! force and the membranes, in master order. It shares the kernels (`forces/`), the noise
//! (`rng`) and the membrane terms with the engine, none of its loops: no cell list, no batches or
//! SIMD, no strips, no long-pair split.

use crate::domain::Domain;
use crate::forces::{fdpd_pair, wall_force, PairParams, WallContact, WallParams};
use crate::ids::IdIndex;
use crate::membranes::{self, beads::Beads};
use crate::model::Model;
use crate::rng;
use crate::state::State;
use crate::walls::Walls;

/// What the oracle reads (the engine's model, state and tables).
pub(crate) struct System<'a> {
    pub model: &'a Model,
    pub state: &'a State,
    /// The full pair table (long pairs included), `nk × nk`.
    pub params: &'a [PairParams],
    pub wall: &'a WallParams,
    pub walls: &'a Walls,
    pub beads: &'a Beads,
    pub index_of_id: &'a IdIndex,
    pub step: u64,
}

/// Forces and torques of the system at its positions and velocities (no predictor), with the
/// noise of its step; master order.
pub(crate) fn forces(s: &System) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (st, m) = (s.state, s.model);
    let nk = m.kinds.len();
    let domain = Domain::of(m);
    let n = st.len();
    let (mut fx, mut fy, mut tq) = (
        vec![m.body_force[0]; n],
        vec![m.body_force[1]; n],
        vec![0.0; n],
    );
    let spin = |i: usize| if m.spin { st.spin[i] } else { 0.0 };
    for i in 0..n {
        for j in i + 1..n {
            let dx = domain.image_x(st.x[i] - st.x[j]);
            let dy = domain.image_y(st.y[i] - st.y[j]);
            let p = &s.params[st.kind[i] as usize * nk + st.kind[j] as usize];
            let r2 = dx * dx + dy * dy;
            if r2 >= p.r_cut * p.r_cut || r2 == 0.0 {
                continue;
            }
            let (xi1, xi2) = rng::pair_noise(m.seed, m.noise, s.step, st.id[i], st.id[j]);
            let f = fdpd_pair::<true>(
                p,
                dx,
                dy,
                r2.sqrt(),
                st.vx[i] - st.vx[j],
                st.vy[i] - st.vy[j],
                0.5 * (spin(i) + spin(j)),
                xi1,
                xi2,
                s.beads.conservative_factor(m, st.id[i], st.id[j]),
            );
            fx[i] += f.fx;
            fy[i] += f.fy;
            fx[j] -= f.fx;
            fy[j] -= f.fy;
            tq[i] += f.torque;
            tq[j] += f.torque;
        }
        s.walls.for_each_nearest(st.x[i], st.y[i], |near| {
            let h = near.signed;
            if h > 0.0 && h < s.wall.r_cut {
                let (xi1, xi2) = rng::wall_noise(m.seed, m.noise, s.step, st.id[i], near.polyline);
                let u = m.polylines[near.polyline as usize].velocity;
                let at = WallContact {
                    dx: st.x[i] - near.wx,
                    dy: st.y[i] - near.wy,
                    h,
                    vx: st.vx[i] - u[0],
                    vy: st.vy[i] - u[1],
                    spin: spin(i),
                };
                let f = wall_force(s.wall, &at, xi1, xi2);
                fx[i] += f.fx;
                fy[i] += f.fy;
                tq[i] += f.torque;
            }
        });
    }
    for cap in &m.capsules {
        let c = s.index_of_id.of(cap.centre_id);
        let beads: Vec<usize> = cap
            .bead_ids
            .iter()
            .map(|&id| s.index_of_id.of(id))
            .collect();
        membranes::add_capsule_forces(cap, m.kbt, m.lx, c, &beads, &st.x, &st.y, |k, a, b| {
            fx[k] += a;
            fy[k] += b;
        });
    }
    (fx, fy, tq)
}
