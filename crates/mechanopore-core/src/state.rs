//! Particle state as structure-of-arrays. The engine sorts the arrays by cell at each rebuild
//! of its neighbour list (`neighbors/verlet.rs`); `id` is the permanent identity of a particle
//! (it keys the random streams) and `kind` indexes `Model::kinds`. `x_ref`, `y_ref` are the
//! positions at the last rebuild, from which the engine rebuilds the same list on a restart
//! (empty: none, the engine rebuilds from the positions).

use crate::error::{invalid_state, Result};

/// Positions, velocities, spins and the forces and torques of the last evaluation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct State {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub spin: Vec<f64>,
    pub fx: Vec<f64>,
    pub fy: Vec<f64>,
    pub torque: Vec<f64>,
    pub id: Vec<u32>,
    pub kind: Vec<u8>,
    /// Positions at the last neighbour-list rebuild (empty, or one entry per particle): a
    /// restart from them rebuilds the same list, so that it continues bitwise.
    pub x_ref: Vec<f64>,
    pub y_ref: Vec<f64>,
}

/// The ten f64 arrays of a state, in one fixed order, borrowed with `&` or `&mut`:
/// `floats!(self, &mut)`.
macro_rules! floats {
    ($s:ident, $($borrow:tt)+) => {
        [
            $($borrow)+ $s.x,
            $($borrow)+ $s.y,
            $($borrow)+ $s.vx,
            $($borrow)+ $s.vy,
            $($borrow)+ $s.spin,
            $($borrow)+ $s.fx,
            $($borrow)+ $s.fy,
            $($borrow)+ $s.torque,
            $($borrow)+ $s.x_ref,
            $($borrow)+ $s.y_ref,
        ]
    };
}

impl State {
    /// Gives back what the arrays' buffers hold beyond their lengths.
    pub fn shrink_to_fit(&mut self) {
        for v in floats!(self, &mut) {
            v.shrink_to_fit();
        }
        self.id.shrink_to_fit();
        self.kind.shrink_to_fit();
    }

    /// Bytes of the arrays' buffers (their capacities).
    pub fn heap_bytes(&self) -> usize {
        8 * floats!(self, &).iter().map(|v| v.capacity()).sum::<usize>()
            + 4 * self.id.capacity()
            + self.kind.capacity()
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Checks lengths, finiteness, unique ids and kind indices.
    pub fn validate(&self, n_kinds: usize) -> Result<()> {
        let n = self.x.len();
        let lens = [
            ("y", self.y.len()),
            ("vx", self.vx.len()),
            ("vy", self.vy.len()),
            ("spin", self.spin.len()),
            ("fx", self.fx.len()),
            ("fy", self.fy.len()),
            ("torque", self.torque.len()),
            ("id", self.id.len()),
            ("kind", self.kind.len()),
        ];
        for (name, len) in lens {
            if len != n {
                return Err(invalid_state(
                    name,
                    format!("has {len} entries, positions have {n}"),
                ));
            }
        }
        if self.x_ref.len() != self.y_ref.len() || !(self.x_ref.is_empty() || self.x_ref.len() == n)
        {
            return Err(invalid_state(
                "x_ref",
                format!(
                    "x_ref and y_ref have {} and {} entries: give both with one entry per \
                     particle ({n}), or neither",
                    self.x_ref.len(),
                    self.y_ref.len()
                ),
            ));
        }
        if n > u32::MAX as usize {
            return Err(invalid_state("x", "too many particles"));
        }
        let arrays = [
            ("x", &self.x),
            ("y", &self.y),
            ("vx", &self.vx),
            ("vy", &self.vy),
            ("spin", &self.spin),
            ("fx", &self.fx),
            ("fy", &self.fy),
            ("torque", &self.torque),
            ("x_ref", &self.x_ref),
            ("y_ref", &self.y_ref),
        ];
        for (name, a) in arrays {
            if let Some(k) = a.iter().position(|v| !v.is_finite()) {
                return Err(invalid_state(name, format!("entry {k} is not finite")));
            }
        }
        if let Some(k) = self.kind.iter().position(|&k| k as usize >= n_kinds) {
            return Err(invalid_state(
                "kind",
                format!("entry {k} is not a known kind index"),
            ));
        }
        let mut ids = self.id.clone();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(invalid_state(
                "id",
                format!("identifier {} is used twice", w[0]),
            ));
        }
        Ok(())
    }

    /// Reorders every array by `order` (new position k holds old particle order[k]) through
    /// `scratch` (at least as long as the state), whose contents are lost: each f64 array is
    /// gathered into it and copied back, so a re-sort allocates nothing (the engine lends its
    /// workspace's velocity records, which the next force evaluation overwrites anyway).
    pub fn permute(&mut self, order: &[u32], scratch: &mut [f64]) {
        fn p<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            let new: Vec<T> = order.iter().map(|&i| v[i as usize]).collect();
            *v = new;
        }
        for v in floats!(self, &mut) {
            // the reference positions may be absent (empty)
            if v.is_empty() {
                continue;
            }
            let tmp = &mut scratch[..order.len()];
            for (t, &i) in tmp.iter_mut().zip(order) {
                *t = v[i as usize];
            }
            v.copy_from_slice(tmp);
        }
        p(&mut self.id, order);
        p(&mut self.kind, order);
    }
}
