//! The engine's parallelism: the worker pool, the fixed chunks of the per-particle loops and the
//! strips of the pair loop, with the raw pointer through which parallel tasks write disjoint
//! indices.
//!
//! Nothing here depends on the thread count: the chunks are fixed ranges of `CHUNK` indices, the
//! strips are fixed by the box, and results are collected in index order, so every sum is taken
//! in the same order on any number of threads.

use rayon::prelude::*;

use crate::error::{invalid_model, Result};

/// A raw pointer that may cross threads. Every use writes indices that the strip/chunk
/// partition makes disjoint between the tasks that run at the same time.
#[derive(Clone, Copy)]
pub(crate) struct SyncPtr<T>(pub(crate) *mut T);
// SAFETY: the pointer is only dereferenced through `at`, whose callers guarantee that tasks
// running at the same time touch disjoint indices.
unsafe impl<T> Send for SyncPtr<T> {}
unsafe impl<T> Sync for SyncPtr<T> {}
impl<T> SyncPtr<T> {
    /// # Safety
    /// `i` is in bounds and no other task touches index `i` concurrently.
    #[inline(always)]
    pub(crate) unsafe fn at(self, i: usize) -> *mut T {
        self.0.add(i)
    }

    /// The elements `r` as a slice (loops over slices vectorise; over `at` they do not, the
    /// compiler having to assume that the pointers alias).
    ///
    /// # Safety
    /// `r` is in bounds and no other task touches it while the slice lives.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn slice<'a>(self, r: std::ops::Range<usize>) -> &'a mut [T] {
        std::slice::from_raw_parts_mut(self.0.add(r.start), r.end - r.start)
    }
}

/// Indices per chunk of the per-particle loops that sum a floating-point value over their
/// particles (the wall pass's virial): each chunk sums its own, in index order, and the chunks'
/// sums are added in chunk order, so this size is part of that value's bits.
pub(crate) const CHUNK: usize = 4096;

/// Indices per chunk of the per-particle passes that sum no floating-point value over particles
/// (drift, predictor, kick, the rebuild test), whose results do not depend on where the chunks
/// end: small enough that two threads share the paper fluid's 36 000 particles evenly (with
/// `CHUNK`, 9 chunks went 5 and 4).
pub(crate) const PASS_CHUNK: usize = 1024;

/// The number of chunks of `n` indices.
#[inline(always)]
pub(crate) fn chunks(n: usize) -> usize {
    n.div_ceil(CHUNK)
}

/// The indices of chunk `c` of `n`.
#[inline(always)]
pub(crate) fn chunk(c: usize, n: usize) -> std::ops::Range<usize> {
    c * CHUNK..((c + 1) * CHUNK).min(n)
}

/// The number of pass chunks (`PASS_CHUNK`) of `n` indices.
#[inline(always)]
pub(crate) fn pass_chunks(n: usize) -> usize {
    n.div_ceil(PASS_CHUNK)
}

/// The indices of pass chunk `c` of `n`.
#[inline(always)]
pub(crate) fn pass_chunk(c: usize, n: usize) -> std::ops::Range<usize> {
    c * PASS_CHUNK..((c + 1) * PASS_CHUNK).min(n)
}

/// The engine's worker threads. With one thread the work runs on the calling thread: handing it
/// to a one-thread rayon pool costs two thread wake-ups per parallel region (about 6 % of a
/// one-thread step, measured). Chunks are evaluated and collected in index order either way, so
/// results do not depend on the thread count.
///
/// [`Pool::enter`] runs a whole batch of steps on one of the pool's threads, so that the
/// parallel regions of each step are forked from inside the pool (rayon's `install` from a
/// pool thread runs directly) instead of being injected from the outside, which would hand
/// every region to a worker and wait for it, twice per region.
#[derive(Clone)]
pub(crate) struct Pool(Option<std::sync::Arc<rayon::ThreadPool>>);

impl Pool {
    pub(crate) fn new(threads: usize) -> Result<Self> {
        if threads <= 1 {
            return Ok(Pool(None));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map(|p| Pool(Some(std::sync::Arc::new(p))))
            .map_err(|e| invalid_model("threads", e.to_string()))
    }

    /// `f()` on one of the pool's threads (on the calling thread without a pool). The work
    /// and its order are the same either way; only where the regions are forked from changes.
    pub(crate) fn enter<R: Send, F: FnOnce() -> R + Send>(&self, f: F) -> R {
        match &self.0 {
            None => f(),
            Some(p) => p.install(f),
        }
    }

    /// `f(0), …, f(count − 1)`, in parallel where there are threads, collected in index order.
    pub(crate) fn map<R: Send, F: Fn(usize) -> R + Sync + Send>(
        &self,
        count: usize,
        f: F,
    ) -> Vec<R> {
        match &self.0 {
            None => (0..count).map(f).collect(),
            Some(p) => p.install(|| (0..count).into_par_iter().map(f).collect()),
        }
    }

    /// [`Pool::map`] with a scratch value made by `init` once per task group (once in all
    /// without threads; rayon's `map_init`) and lent to `f` for each index it runs: for
    /// buffers whose contents do not matter between indices.
    pub(crate) fn map_init<S, R: Send, I, F>(&self, count: usize, init: I, f: F) -> Vec<R>
    where
        I: Fn() -> S + Sync + Send,
        F: Fn(&mut S, usize) -> R + Sync + Send,
    {
        match &self.0 {
            None => {
                let mut s = init();
                (0..count).map(|k| f(&mut s, k)).collect()
            }
            Some(p) => p.install(|| (0..count).into_par_iter().map_init(&init, &f).collect()),
        }
    }

    pub(crate) fn for_each<F: Fn(usize) + Sync + Send>(&self, count: usize, f: F) {
        match &self.0 {
            None => (0..count).for_each(f),
            Some(p) => p.install(|| (0..count).into_par_iter().for_each(f)),
        }
    }

    /// `f(k, &mut items[k])` for every k, in parallel (each task owns its item).
    pub(crate) fn for_each_mut<T: Send, F: Fn(usize, &mut T) + Sync + Send>(
        &self,
        items: &mut [T],
        f: F,
    ) {
        match &self.0 {
            None => items.iter_mut().enumerate().for_each(|(k, t)| f(k, t)),
            Some(p) => p.install(|| items.par_iter_mut().enumerate().for_each(|(k, t)| f(k, t))),
        }
    }
}

/// The cell columns cut into an even number of strips (fixed by the box, not by the threads).
/// A strip writes only to its own cells and the first column of the next strip, so the even
/// strips run in parallel, then the odd ones.
#[derive(Debug, Clone)]
pub(crate) struct Strips(Vec<(usize, usize)>);

impl Strips {
    /// Strips of about two columns each over `ncx` columns, at least two, an even number.
    pub(crate) fn new(ncx: usize) -> Strips {
        let mut ns = (ncx / 2).max(2);
        if ns % 2 == 1 {
            ns -= 1;
        }
        Strips(
            (0..ns)
                .map(|s| (s * ncx / ns, (s + 1) * ncx / ns))
                .collect(),
        )
    }

    /// Calls `f(item, c0, c1)` for each strip [c0, c1) with its own entry of `items` (one per
    /// strip), in parallel.
    pub(crate) fn for_each_mut<T: Send, F: Fn(&mut T, usize, usize) + Sync + Send>(
        &self,
        pool: &Pool,
        items: &mut [T],
        f: F,
    ) {
        let strips = &self.0;
        assert_eq!(items.len(), strips.len(), "one item per strip");
        pool.for_each_mut(items, |s, item| f(item, strips[s].0, strips[s].1));
    }

    /// The number of strips.
    pub(crate) fn len(&self) -> usize {
        self.0.len()
    }

    /// `f(s)` of every strip s, in two phases (even strips in parallel, then odd strips); the
    /// values in strip order.
    /// Each task group gets a scratch value from `init` ([`Pool::map_init`]), lent to `f`.
    #[inline]
    pub(crate) fn run<S, I, F>(&self, pool: &Pool, init: I, f: F) -> Vec<f64>
    where
        I: Fn() -> S + Sync + Send,
        F: Fn(&mut S, usize) -> f64 + Sync + Send,
    {
        let ns = self.0.len();
        let mut values = vec![0.0; ns];
        for phase in 0..2 {
            // strips phase, phase + 2, phase + 4, ...
            let count = ns.saturating_sub(phase).div_ceil(2);
            let v: Vec<f64> = pool.map_init(count, &init, |s, t| f(s, phase + 2 * t));
            for (t, val) in v.into_iter().enumerate() {
                values[phase + 2 * t] = val;
            }
        }
        values
    }
}
