//! Which particles form the capsules: per identifier, its capsule and its place on the ring, and
//! the bonded-neighbour rule of the capsule–capsule pairs (physics.md §5.4).

use crate::error::{invalid_model, Result};
use crate::ids::IdIndex;
use crate::model::Model;

/// Per identifier from the smallest capsule identifier to the largest: (capsule, bead index)
/// for membrane beads, (capsule, u32::MAX) for a centre bead, (u32::MAX, 0) for a particle of
/// no capsule; identifiers outside that range are of no capsule. (Capsules are inserted with
/// consecutive identifiers, so the table holds about as many entries as there are capsule
/// particles, not one per particle.)
#[derive(Debug, Clone, Default)]
pub(crate) struct Beads {
    first: u32,
    table: Vec<(u32, u32)>,
}

/// The entry of a particle of no capsule.
const NONE: (u32, u32) = (u32::MAX, 0);

impl Beads {
    /// Bytes of the table.
    pub(crate) fn heap_bytes(&self) -> usize {
        8 * self.table.capacity()
    }

    /// The table of the model's capsules; `index_of_id` spans every capsule's identifiers.
    /// Refuses a capsule that names an identifier no particle has, and a particle named twice.
    pub(crate) fn new(model: &Model, index_of_id: &IdIndex) -> Result<Beads> {
        // every identifier first, so that the table below spans existing particles' only
        for (c, cap) in model.capsules.iter().enumerate() {
            let mut ids = cap.bead_ids.iter().chain(std::iter::once(&cap.centre_id));
            if let Some(id) = ids.find(|&&id| index_of_id.get(id).is_none()) {
                return Err(invalid_model(
                    format!("capsules[{c}].bead_ids"),
                    format!("no particle has identifier {id}"),
                ));
            }
        }
        let ids = model
            .capsules
            .iter()
            .flat_map(|c| c.bead_ids.iter().chain(std::iter::once(&c.centre_id)));
        let (lo, hi) = ids.fold((u32::MAX, 0), |(lo, hi), &id| (lo.min(id), hi.max(id)));
        let first = if lo > hi { 0 } else { lo };
        let len = if lo > hi { 0 } else { (hi - lo) as usize + 1 };
        let mut bead_of = vec![NONE; len];
        for (c, cap) in model.capsules.iter().enumerate() {
            for (b, &id) in cap
                .bead_ids
                .iter()
                .chain(std::iter::once(&cap.centre_id))
                .enumerate()
            {
                let field = format!("capsules[{c}].bead_ids");
                let slot = &mut bead_of[(id - first) as usize];
                if slot.0 != u32::MAX {
                    return Err(invalid_model(
                        field,
                        format!("particle {id} is in two capsules or twice"),
                    ));
                }
                let bead = if b < cap.bead_ids.len() {
                    b as u32
                } else {
                    u32::MAX
                };
                *slot = (c as u32, bead);
            }
        }
        Ok(Beads {
            first,
            table: bead_of,
        })
    }

    /// The entry of `id`.
    #[inline(always)]
    fn of(&self, id: u32) -> (u32, u32) {
        id.checked_sub(self.first)
            .and_then(|k| self.table.get(k as usize))
            .copied()
            .unwrap_or(NONE)
    }

    /// Whether `id` is a membrane bead (of any capsule; not a centre bead).
    #[inline]
    pub(crate) fn is_ring_bead(&self, id: u32) -> bool {
        let (c, b) = self.of(id);
        c != u32::MAX && b != u32::MAX
    }

    /// Whether `id` is a membrane bead of capsule `c`.
    #[inline]
    pub(crate) fn is_ring_bead_of(&self, id: u32, c: usize) -> bool {
        let (bc, b) = self.of(id);
        bc == c as u32 && b != u32::MAX
    }

    /// 0 for bonded membrane neighbours (k, k+1) without `bonded_conservative`, else 1
    /// (physics.md §5.4).
    #[inline]
    pub(crate) fn conservative_factor(&self, m: &Model, a: u32, b: u32) -> f64 {
        let (ca, ba) = self.of(a);
        let (cb, bb) = self.of(b);
        if ca == cb && ca != u32::MAX && ba != u32::MAX && bb != u32::MAX {
            let cap = &m.capsules[ca as usize];
            let d = ba.abs_diff(bb);
            if (d == 1 || d as usize == cap.bead_ids.len() - 1) && !cap.bonded_conservative {
                return 0.0;
            }
        }
        1.0
    }
}
