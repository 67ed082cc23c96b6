//! Neighbours: who interacts with whom, in an order that does not depend on the thread count.
//!
//! The Verlet list (`verlet.rs`) lists the pairs within the grid cutoff + a skin; at each
//! rebuild (a particle moved more than skin/2 from the middle of all the displacements, or every
//! `sort_every` steps) the particles are
//! binned by a counting sort (`cells.rs`; cells of at least the list cutoff, x-major order) and
//! the state arrays themselves are permuted into that order. Between rebuilds there is no
//! binning and no gather: the pair loop reads the sorted state arrays (and the predicted
//! velocities of `work.rs`) through the list. Pair forces are summed in a fixed order: the cell
//! columns are cut into an even number of strips (fixed by the box, not by the threads;
//! `parallel::Strips`); a strip writes only to its own particles and those of the first column
//! of the next strip, so even strips run in parallel, then odd strips. Results are bitwise equal
//! on any thread count. Kind pairs with a cutoff beyond the cell (capsule–capsule) are masked in
//! the list loop and searched directly over their few particles (`long.rs`).

#[allow(unsafe_code)]
pub(crate) mod cells;
pub(crate) mod long;
#[allow(unsafe_code)]
pub(crate) mod verlet;
#[allow(unsafe_code)]
pub(crate) mod work;
