//! The predictor of the modified velocity-Verlet step (physics.md §3): the forces of a step are
//! evaluated at predicted velocities ṽ = v + λ Δt F/m, ω̃ = ω + λ Δt τ/I, gathered here with the
//! forces' working arrays, in the state's own order (no gather: the state is in cell order).

use crate::model::Model;
use crate::neighbors::work::Work;
use crate::parallel::{chunk, chunks, Pool};
use crate::state::State;

/// Fills `w` (the state's order) with the predicted velocities and spins (`lambda_dt` = λΔt; 0 evaluates at the velocities themselves;
/// spins are 0 without spin) and zero forces.
pub(crate) fn predict(pool: &Pool, st: &State, model: &Model, lambda_dt: f64, w: &mut Work) {
    let n = st.len();
    w.resize(n);
    let (km, ki) = (lambda_dt / model.mass, lambda_dt / model.inertia);
    let spin_on = model.spin;
    let wp = w.ptrs();
    pool.for_each(chunks(n), |c| {
        for k in chunk(c, n) {
            let i = k;
            // SAFETY: chunks are disjoint ranges of k.
            unsafe {
                *wp.vx.at(k) = st.vx[i] + km * st.fx[i];
                *wp.vy.at(k) = st.vy[i] + km * st.fy[i];
                *wp.spin.at(k) = if spin_on {
                    st.spin[i] + ki * st.torque[i]
                } else {
                    0.0
                };
                *wp.fx.at(k) = 0.0;
                *wp.fy.at(k) = 0.0;
                *wp.tq.at(k) = 0.0;
            }
        }
    });
}
