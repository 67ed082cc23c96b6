//! The predictor of the modified velocity-Verlet step (physics.md §3): the forces of a step are
//! evaluated at predicted velocities ṽ = v + λ Δt F/m, ω̃ = ω + λ Δt τ/I, gathered here with the
//! forces' working arrays, in the state's own order (no gather: the state is in cell order).

use crate::model::Model;
use crate::neighbors::work::{Slot, Work};
use crate::parallel::{pass_chunk, pass_chunks, Pool};
use crate::state::State;

/// Fills `w` (the state's order) with the predicted velocities and spins (`lambda_dt` = λΔt; 0
/// evaluates at the velocities themselves; spins are 0 without spin) and zero forces.
pub(crate) fn predict(pool: &Pool, st: &State, model: &Model, lambda_dt: f64, w: &mut Work) {
    let n = st.len();
    w.resize(n);
    let (km, ki) = (lambda_dt / model.mass, lambda_dt / model.inertia);
    let spin_on = model.spin;
    let wp = w.ptrs();
    pool.for_each(pass_chunks(n), |c| {
        let r = pass_chunk(c, n);
        // SAFETY: chunks are disjoint ranges of k.
        let (vx, vy, spin, f) = unsafe {
            (
                wp.vx.slice(r.clone()),
                wp.vy.slice(r.clone()),
                wp.spin.slice(r.clone()),
                wp.f.slice(r.clone()),
            )
        };
        let (svx, svy, sfx, sfy) = (
            &st.vx[r.clone()],
            &st.vy[r.clone()],
            &st.fx[r.clone()],
            &st.fy[r.clone()],
        );
        for k in 0..r.len() {
            vx[k] = svx[k] + km * sfx[k];
            vy[k] = svy[k] + km * sfy[k];
        }
        if spin_on {
            let (sw, stq) = (&st.spin[r.clone()], &st.torque[r]);
            for k in 0..spin.len() {
                spin[k] = sw[k] + ki * stq[k];
            }
        } else {
            spin.fill(0.0);
        }
        f.fill(Slot::default());
    });
}
