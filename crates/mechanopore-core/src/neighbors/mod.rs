//! Neighbours: who interacts with whom, in an order that does not depend on the thread count.
//!
//! The cell list (`cells.rs`) is rebuilt every step by a counting sort (cells at least the
//! largest cutoff of the solvent, x-major order); the particles are gathered into working copies
//! in cell order (`work.rs`). Pair forces are summed in a fixed order (`traversal.rs`): the cell
//! columns are cut into an even number of strips (fixed by the box, not by the threads;
//! `parallel::Strips`); a strip writes only to its own cells and the first column of the next
//! strip, so even strips run in parallel, then odd strips. Results are bitwise equal on any thread
//! count. Kind pairs with a cutoff beyond the cell (capsule–capsule) are masked in the cell loop
//! and searched directly over their few particles (`long.rs`).

#[allow(unsafe_code)]
pub(crate) mod cells;
pub(crate) mod long;
#[allow(unsafe_code)]
pub(crate) mod traversal;
pub(crate) mod work;
