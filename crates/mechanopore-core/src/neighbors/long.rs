//! Long pairs: kind pairs whose cutoff exceeds the grid cell (capsule–capsule, rc = 1.5;
//! physics.md §2.7). The cell loop masks them; they are searched here directly over their few
//! particles, with the bonded-neighbour rule of physics.md §5.4. Serial, in identifier order, so
//! the sums do not depend on the thread count.

use super::work::Work;
use crate::domain::Domain;
use crate::forces::{fdpd_pair, PairParams};
use crate::membranes::beads::Beads;
use crate::model::Model;
use crate::rng;
use crate::state::State;

/// A pair entry that never interacts (finite, so masking it cannot make NaN).
pub(crate) const MASKED: PairParams = PairParams {
    a: 0.0,
    gamma_par: 0.0,
    gamma_perp: 0.0,
    sigma_par_dt: 0.0,
    sigma_perp_dt: 0.0,
    r_cut: 0.0,
    inv_r_cut: 0.0,
};

/// The cell-loop table (long pairs masked) and the long-pair flags.
pub(crate) fn grid_table(model: &Model, all: &[PairParams]) -> (Vec<PairParams>, Vec<bool>) {
    let cut = model.grid_cutoff();
    let long: Vec<bool> = all.iter().map(|p| p.r_cut > cut).collect();
    let grid = all
        .iter()
        .zip(&long)
        .map(|(p, &l)| if l { MASKED } else { *p })
        .collect();
    (grid, long)
}

/// The long kind pairs and the particles that take part in them.
#[derive(Debug, Clone)]
pub(crate) struct LongPairs {
    nk: usize,
    /// Per kind pair: whether it is a long pair (cutoff beyond the grid cell).
    long: Vec<bool>,
    /// Identifiers of the particles whose kind takes part in a long pair, sorted.
    ids: Vec<u32>,
}

impl LongPairs {
    /// From the long-pair flags of `grid_table` and the particles of `state`.
    pub(crate) fn new(nk: usize, long: Vec<bool>, state: &State) -> LongPairs {
        let long_kind: Vec<bool> = (0..nk).map(|k| (0..nk).any(|j| long[k * nk + j])).collect();
        let mut ids: Vec<u32> = state
            .id
            .iter()
            .zip(&state.kind)
            .filter(|(_, &k)| long_kind[k as usize])
            .map(|(&id, _)| id)
            .collect();
        ids.sort_unstable();
        LongPairs { nk, long, ids }
    }

    /// The identifiers of the particles that take part in long pairs.
    pub(crate) fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// Whether no particle takes part in a long pair.
    pub(crate) fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Adds the long-pair forces to `work` (`index` maps an identifier to its array index;
    /// positions from `st`, predicted velocities from `work`; `params` is the full table);
    /// returns Σ r·F^C.
    // the state and the working arrays are separate borrows (the state is read, the working
    // arrays written), so they come as two arguments
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn add_forces(
        &self,
        m: &Model,
        params: &[PairParams],
        beads: &Beads,
        step: u64,
        index: impl Fn(u32) -> usize,
        st: &State,
        work: &mut Work,
    ) -> f64 {
        let State { x, y, id, kind, .. } = st;
        let Work { v, f: out } = work;
        let (vx, vy, spin) = (
            |k: usize| v[k].0[0],
            |k: usize| v[k].0[1],
            |k: usize| v[k].0[2],
        );
        let domain = Domain::of(m);
        let nk = self.nk;
        let mut virial = 0.0;
        let idx: Vec<usize> = self.ids.iter().map(|&id| index(id)).collect();
        for a in 0..idx.len() {
            let i = idx[a];
            let ki = kind[i] as usize;
            for &j in &idx[a + 1..] {
                let kj = kind[j] as usize;
                if !self.long[ki * nk + kj] {
                    continue;
                }
                let p = &params[ki * nk + kj];
                let dx = domain.image_x(x[i] - x[j]);
                let dy = domain.image_y(y[i] - y[j]);
                let r2 = dx * dx + dy * dy;
                if r2 >= p.r_cut * p.r_cut || r2 == 0.0 {
                    continue;
                }
                let conservative = beads.conservative_factor(m, id[i], id[j]);
                let (xi1, xi2) = rng::pair_noise(m.seed, m.noise, step, id[i], id[j]);
                let f = fdpd_pair::<true>(
                    p,
                    dx,
                    dy,
                    r2.sqrt(),
                    vx(i) - vx(j),
                    vy(i) - vy(j),
                    0.5 * (spin(i) + spin(j)),
                    xi1,
                    xi2,
                    conservative,
                );
                let v = [f.fx, f.fy, f.torque];
                out[i].add(v);
                out[j].add_reaction(v);
                virial += f.virial;
            }
        }
        virial
    }
}
