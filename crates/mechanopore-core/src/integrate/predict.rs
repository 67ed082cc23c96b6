//! The predictor of the modified velocity-Verlet step (physics.md §3): the forces of a step are
//! evaluated at predicted velocities ṽ = v + λ Δt F/m, ω̃ = ω + λ Δt τ/I, gathered here with the
//! positions into the cell-ordered working copies.

use crate::model::Model;
use crate::neighbors::work::Work;
use crate::parallel::{chunk, chunks, Pool};
use crate::state::State;

/// Fills `w` in cell order (`order` maps a slot to its master index) with the positions, the
/// predicted velocities and spins (`lambda_dt` = λΔt; 0 evaluates at the velocities themselves;
/// spins are 0 without spin) and zero forces.
pub(crate) fn predict(
    pool: &Pool,
    st: &State,
    order: &[u32],
    model: &Model,
    lambda_dt: f64,
    w: &mut Work,
) {
    let n = st.len();
    w.resize(n);
    let (km, ki) = (lambda_dt / model.mass, lambda_dt / model.inertia);
    let spin_on = model.spin;
    let wp = w.ptrs();
    pool.for_each(chunks(n), |c| {
        for k in chunk(c, n) {
            let i = order[k] as usize;
            // SAFETY: chunks are disjoint ranges of k.
            unsafe {
                *wp.x.at(k) = st.x[i];
                *wp.y.at(k) = st.y[i];
                *wp.vx.at(k) = st.vx[i] + km * st.fx[i];
                *wp.vy.at(k) = st.vy[i] + km * st.fy[i];
                *wp.spin.at(k) = if spin_on {
                    st.spin[i] + ki * st.torque[i]
                } else {
                    0.0
                };
                *wp.id.at(k) = st.id[i];
                *wp.kind.at(k) = st.kind[i];
                *wp.fx.at(k) = 0.0;
                *wp.fy.at(k) = 0.0;
                *wp.tq.at(k) = 0.0;
            }
        }
    });
}
