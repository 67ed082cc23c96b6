//! The array index of the particles that the engine looks up by identifier: the capsules' beads
//! and centres and the particles of long pairs. The arrays are re-sorted at every list rebuild,
//! so the index is refreshed there. It spans the range of those identifiers only (4 B per
//! identifier in it), not every particle's: a fluid of a million particles around one capsule
//! keeps a table of about a hundred entries.

/// An identifier → array index table over the identifiers `first..first + index.len()`.
#[derive(Debug, Clone, Default)]
pub(crate) struct IdIndex {
    first: u32,
    index: Vec<u32>,
}

/// The entry of an identifier that no particle has.
const ABSENT: u32 = u32::MAX;

impl IdIndex {
    /// The table over the range of `wanted` (empty without any) up to the largest of the
    /// state's identifiers `ids`, filled from them.
    pub(crate) fn new(wanted: impl IntoIterator<Item = u32>, ids: &[u32]) -> IdIndex {
        let (lo, hi) = wanted
            .into_iter()
            .fold((u32::MAX, 0), |(lo, hi), id| (lo.min(id), hi.max(id)));
        // a wanted identifier beyond every particle's has no entry to keep
        let hi = hi.min(ids.iter().copied().max().unwrap_or(0));
        let mut t = if lo > hi {
            IdIndex::default()
        } else {
            IdIndex {
                first: lo,
                index: vec![ABSENT; (hi - lo) as usize + 1],
            }
        };
        t.refresh(ids);
        t
    }

    /// Sets every entry from the state's identifiers (after the arrays moved).
    pub(crate) fn refresh(&mut self, ids: &[u32]) {
        for (k, &id) in ids.iter().enumerate() {
            if let Some(e) = self.index.get_mut(id.wrapping_sub(self.first) as usize) {
                *e = k as u32;
            }
        }
    }

    /// The array index of `id`, if the table spans it and a particle has it.
    #[inline]
    pub(crate) fn get(&self, id: u32) -> Option<usize> {
        match self.index.get(id.wrapping_sub(self.first) as usize) {
            Some(&k) if k != ABSENT => Some(k as usize),
            _ => None,
        }
    }

    /// The array index of `id`, which the table spans and a particle has (checked when the
    /// engine was built).
    #[inline]
    pub(crate) fn of(&self, id: u32) -> usize {
        self.get(id)
            .unwrap_or_else(|| panic!("identifier {id} is not indexed"))
    }

    /// Bytes of the table.
    pub(crate) fn heap_bytes(&self) -> usize {
        4 * self.index.capacity()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table spans the wanted range only, finds each wanted identifier after a re-sort,
    /// and answers None outside its range and for identifiers no particle has.
    #[test]
    fn spans_the_wanted_identifiers_and_follows_the_arrays() {
        let mut ids: Vec<u32> = (0..1000).collect();
        let mut t = IdIndex::new([500, 520, 510], &ids);
        assert_eq!(t.heap_bytes(), 4 * 21);
        assert_eq!(
            (t.get(500), t.get(520), t.get(499), t.get(521)),
            (Some(500), Some(520), None, None)
        );
        ids.reverse();
        t.refresh(&ids);
        assert_eq!(t.of(500), 499);
        assert_eq!(t.of(510), 489);
        let without: Vec<u32> = (0..1000).filter(|&id| id != 505).collect();
        let t = IdIndex::new([500, 520], &without);
        assert_eq!((t.get(505), t.get(506)), (None, Some(505)));
        assert_eq!(IdIndex::new([], &ids).get(0), None);
    }
}
