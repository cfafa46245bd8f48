//! Passes over many samples in fixed chunks of [`CHUNK`]: on every core with the
//! `parallel` feature, one after another without it. The chunks and the order in which
//! their results are combined are the same either way, so a result depends neither on
//! the build nor on the number of cores; inputs of one chunk or less (every window, every
//! bundled recording) are computed exactly as a single loop computes them.

use alloc::vec::Vec;

/// Samples per chunk.
pub(crate) const CHUNK: usize = 1 << 16;

/// `map` of each chunk of `items` (with the index of its first item), the results
/// combined in order by `combine`; `None` for no items.
pub(crate) fn fold_chunks<V: Sync, T: Send>(
    items: &[V],
    map: impl Fn(usize, &[V]) -> T + Sync + Send,
    combine: impl FnMut(T, T) -> T,
) -> Option<T> {
    if items.len() <= CHUNK {
        return (!items.is_empty()).then(|| map(0, items));
    }
    #[cfg(feature = "parallel")]
    let parts: Vec<T> = {
        use rayon::prelude::*;
        items.par_chunks(CHUNK).enumerate().map(|(k, c)| map(k * CHUNK, c)).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let parts: Vec<T> = items.chunks(CHUNK).enumerate().map(|(k, c)| map(k * CHUNK, c)).collect();
    parts.into_iter().reduce(combine)
}

/// `f` of every item, in order.
pub(crate) fn map<V: Sync, U: Send>(items: &[V], f: impl Fn(&V) -> U + Sync + Send) -> Vec<U> {
    #[cfg(feature = "parallel")]
    if items.len() > CHUNK {
        use rayon::prelude::*;
        return items.par_iter().with_min_len(CHUNK / 4).map(f).collect();
    }
    items.iter().map(f).collect()
}

/// `f` of every item, in order, each item on whichever core is free with the `parallel`
/// feature (for few items of much work each: the windows of a recording).
pub(crate) fn map_each<V: Sync, U: Send>(items: &[V], f: impl Fn(&V) -> U + Sync + Send) -> Vec<U> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.par_iter().map(f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    items.iter().map(f).collect()
}
