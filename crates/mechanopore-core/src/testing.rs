//! Fixtures shared by the crate's unit tests (compiled for tests only).

use crate::model::{FluidSide, PolylineModel};
use crate::state::State;

/// A reproducible stream of uniform numbers in [0, 1) (a 64-bit LCG, its top 53 bits).
pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The paper's 300 × 40 converging–diverging channel with W = 12 (walls 14 rc deep in the
/// constriction, x = 140 to 160), its two polylines with the fluid on their left.
pub(crate) fn paper_constriction() -> Vec<PolylineModel> {
    let d = 14.0;
    let bottom = vec![
        [0.0, 0.0],
        [70.0, 0.0],
        [140.0, d],
        [160.0, d],
        [230.0, 0.0],
        [300.0, 0.0],
    ];
    let top: Vec<[f64; 2]> = bottom.iter().rev().map(|p| [p[0], 40.0 - p[1]]).collect();
    [bottom, top]
        .into_iter()
        .map(|points| PolylineModel {
            points,
            fluid_side: FluidSide::Left,
            closed: false,
            velocity: [0.0, 0.0],
        })
        .collect()
}

/// Particles of kind 0 at `positions`, identifiers in order, each with the velocity and spin
/// (vx, vy, ω) that `motion` gives it, forces and torques 0.
pub(crate) fn particles(
    positions: impl Iterator<Item = (f64, f64)>,
    mut motion: impl FnMut() -> [f64; 3],
) -> State {
    let mut st = State::default();
    for (k, (x, y)) in positions.enumerate() {
        st.x.push(x);
        st.y.push(y);
        let [vx, vy, w] = motion();
        st.vx.push(vx);
        st.vy.push(vy);
        st.spin.push(w);
        for f in [&mut st.fx, &mut st.fy, &mut st.torque] {
            f.push(0.0);
        }
        st.id.push(k as u32);
        st.kind.push(0);
    }
    st
}
