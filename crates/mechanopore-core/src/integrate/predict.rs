//! The predictor of the modified velocity-Verlet step (physics.md §3): the forces of a step are
//! evaluated at predicted velocities ṽ = v + λ Δt F/m, ω̃ = ω + λ Δt τ/I, gathered here with the
//! forces' working arrays, in the state's own order (no gather: the state is in cell order).

use crate::model::Model;
use crate::neighbors::work::{Slot, Work, REC};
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
        // SAFETY: chunks are disjoint ranges of k, and of their records.
        let (v, f) = unsafe {
            (
                wp.v.slice(REC * r.start..REC * r.end),
                wp.f.slice(r.clone()),
            )
        };
        let (svx, svy, sfx, sfy) = (
            &st.vx[r.clone()],
            &st.vy[r.clone()],
            &st.fx[r.clone()],
            &st.fy[r.clone()],
        );
        let (sw, stq) = (&st.spin[r.clone()], &st.torque[r]);
        let recs = v.chunks_exact_mut(REC);
        let lin = svx.iter().zip(sfx).zip(svy.iter().zip(sfy));
        // two loops, so that neither branches per particle
        if spin_on {
            for ((rec, ((vx, fx), (vy, fy))), (w, tq)) in recs.zip(lin).zip(sw.iter().zip(stq)) {
                rec[0] = vx + km * fx;
                rec[1] = vy + km * fy;
                rec[2] = w + ki * tq;
            }
        } else {
            for (rec, ((vx, fx), (vy, fy))) in recs.zip(lin) {
                rec[0] = vx + km * fx;
                rec[1] = vy + km * fy;
                rec[2] = 0.0;
            }
        }
        f.fill(Slot::default());
    });
}
