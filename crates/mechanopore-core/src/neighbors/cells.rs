//! The cell grid and its binning by a counting sort: cells of at least a given edge, x-major
//! order, and the array index of each cell-order slot. The walls classify the cells of the grid
//! cutoff (`Grid::new`); the Verlet list bins on cells of the list cutoff (`Grid::with_edge`).

use crate::model::Model;
use crate::parallel::{Pool, Strips, SyncPtr};

/// The cell grid of the neighbour search.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Grid {
    pub ncx: usize,
    pub ncy: usize,
    pub inv_csx: f64,
    pub inv_csy: f64,
}

impl Grid {
    /// Cells of at least the grid cutoff (the largest cutoff of the solvent and the walls);
    /// at least one row between walls.
    pub(crate) fn new(model: &Model) -> Grid {
        let cut = model.grid_cutoff();
        let ncx = (model.lx / cut).floor() as usize;
        let ncy = ((model.ly / cut).floor() as usize).max(1);
        Grid {
            ncx,
            ncy,
            inv_csx: ncx as f64 / model.lx,
            inv_csy: ncy as f64 / model.ly,
        }
    }

    /// Cells of at least `edge`, which must be at most lx / 3 (and ly / 3 when y is periodic):
    /// at least three columns (and rows when periodic), so that the half stencil never meets a
    /// cell twice.
    pub(crate) fn with_edge(model: &Model, edge: f64) -> Grid {
        let ncx = ((model.lx / edge).floor() as usize).max(3);
        let ncy = ((model.ly / edge).floor() as usize).max(if model.periodic_y { 3 } else { 1 });
        Grid {
            ncx,
            ncy,
            inv_csx: ncx as f64 / model.lx,
            inv_csy: ncy as f64 / model.ly,
        }
    }

    /// The cell of a point of the box (clamped into the grid; x-major).
    #[inline(always)]
    pub(crate) fn cell(&self, x: f64, y: f64) -> usize {
        let cx = ((x * self.inv_csx) as isize).clamp(0, self.ncx as isize - 1) as usize;
        let cy = ((y * self.inv_csy) as isize).clamp(0, self.ncy as isize - 1) as usize;
        cx * self.ncy + cy
    }
}

/// The particles binned by cell, and the strips of the pair loop over its columns.
#[derive(Debug, Clone)]
pub(crate) struct CellList {
    pub grid: Grid,
    pub strips: Strips,
    /// First cell-order slot of each cell, then the end (`ncx · ncy + 1` entries).
    pub cell_start: Vec<u32>,
    /// Per-thread cell counts of the binning, then their first slots (`bin`).
    hist: Vec<u32>,
}

impl CellList {
    /// Bytes of the buffers (cell starts, the binning's counts).
    pub(crate) fn heap_bytes(&self) -> usize {
        4 * (self.cell_start.capacity() + self.hist.capacity())
    }

    /// The cells of `grid` (binned by `bin`).
    pub(crate) fn new(grid: Grid) -> CellList {
        CellList {
            grid,
            strips: Strips::new(grid.ncx),
            cell_start: vec![0; grid.ncx * grid.ncy + 1],
            hist: Vec::new(),
        }
    }

    /// Sorts the particles by cell into `cell_start` and `order` (the array index of each
    /// cell-order slot; its first `x.len()` entries; the caller's buffer, which lives only as
    /// long as a rebuild needs it): a stable counting sort, so the
    /// order depends on the state only. The index range is cut into one part per thread; each
    /// part is counted and then scattered on its own, after a serial pass that gives part p of
    /// cell c its first slot (all parts before p in cell c, then p). This is the serial stable
    /// sort's result for any number of parts, so the thread count never changes it.
    pub(crate) fn bin(
        &mut self,
        pool: &Pool,
        threads: usize,
        x: &[f64],
        y: &[f64],
        order: &mut [u32],
    ) {
        let n = x.len();
        let g = self.grid;
        let ncell = g.ncx * g.ncy;
        let parts = threads.clamp(1, n.max(1));
        let per = n.div_ceil(parts);
        assert!(order.len() >= n, "the sort order needs {n} entries");
        self.hist.resize(parts * ncell, 0);
        let hp = SyncPtr(self.hist.as_mut_ptr());
        pool.for_each(parts, |p| {
            // SAFETY: part p owns row p of hist and the index range [p·per, (p+1)·per).
            let h = unsafe { std::slice::from_raw_parts_mut(hp.at(p * ncell), ncell) };
            h.fill(0);
            for i in p * per..((p + 1) * per).min(n) {
                h[g.cell(x[i], y[i])] += 1;
            }
        });
        let mut next = 0u32;
        for c in 0..ncell {
            self.cell_start[c] = next;
            for p in 0..parts {
                let h = &mut self.hist[p * ncell + c];
                let count = *h;
                *h = next;
                next += count;
            }
        }
        self.cell_start[ncell] = next;
        // fresh pointers: the serial pass above borrowed hist mutably
        let hp = SyncPtr(self.hist.as_mut_ptr());
        let op = SyncPtr(order.as_mut_ptr());
        pool.for_each(parts, |p| {
            // SAFETY: row p is part p's; the slots it hands out are disjoint from every other
            // part's (they are counted apart above) and lie below n.
            let h = unsafe { std::slice::from_raw_parts_mut(hp.at(p * ncell), ncell) };
            for i in p * per..((p + 1) * per).min(n) {
                // the cell again (the same operations as the count: the same cell), rather
                // than 4 bytes per particle kept between rebuilds
                let c = g.cell(x[i], y[i]);
                unsafe { *op.at(h[c] as usize) = i as u32 };
                h[c] += 1;
            }
        });
    }
}
