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
#[cfg_attr(feature = "pass-timing", track_caller)]
pub(crate) fn fold_chunks<V: Sync, T: Send>(
    items: &[V],
    map: impl Fn(usize, &[V]) -> T + Sync + Send,
    combine: impl FnMut(T, T) -> T,
) -> Option<T> {
    if items.len() <= CHUNK {
        return (!items.is_empty()).then(|| map(0, items));
    }
    #[cfg(feature = "pass-timing")]
    let _pass = Probe::new(core::panic::Location::caller());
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
#[cfg_attr(feature = "pass-timing", track_caller)]
pub(crate) fn map<V: Sync, U: Send>(items: &[V], f: impl Fn(&V) -> U + Sync + Send) -> Vec<U> {
    let mut out = Vec::new();
    map_into(items, &mut out, f);
    out
}

/// [`map`] into `out`, whose memory is used again (its contents are replaced).
#[cfg_attr(feature = "pass-timing", track_caller)]
pub(crate) fn map_into<V: Sync, U: Send>(items: &[V], out: &mut Vec<U>, f: impl Fn(&V) -> U + Sync + Send) {
    out.clear();
    #[cfg(feature = "parallel")]
    if items.len() > CHUNK {
        #[cfg(feature = "pass-timing")]
        let _pass = Probe::new(core::panic::Location::caller());
        use rayon::prelude::*;
        items.par_iter().with_min_len(CHUNK / 4).map(f).collect_into_vec(out);
        return;
    }
    out.extend(items.iter().map(f));
}

/// `f` applied to every item in place, in chunks on every core for many.
pub(crate) fn update<V: Send>(items: &mut [V], f: impl Fn(&mut V) + Sync + Send) {
    #[cfg(feature = "parallel")]
    if items.len() > CHUNK {
        use rayon::prelude::*;
        items.par_chunks_mut(CHUNK).for_each(|c| c.iter_mut().for_each(&f));
        return;
    }
    items.iter_mut().for_each(f);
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

/// `a()` and `b()`, side by side on two cores with the `parallel` feature (for two serial
/// parts of work that do not depend on each other), one after the other without it.
pub(crate) fn join<A: Send, B: Send>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B + Send) -> (A, B) {
    #[cfg(feature = "parallel")]
    {
        rayon::join(a, b)
    }
    #[cfg(not(feature = "parallel"))]
    {
        (a(), b())
    }
}

/// With the `pass-timing` feature (for profiling, never in a release): each pass over
/// more than one chunk prints its wall time and where it was called from to standard
/// error when it ends.
#[cfg(feature = "pass-timing")]
struct Probe(&'static core::panic::Location<'static>, std::time::Instant);

#[cfg(feature = "pass-timing")]
impl Probe {
    fn new(at: &'static core::panic::Location<'static>) -> Self {
        Probe(at, std::time::Instant::now())
    }
}

#[cfg(feature = "pass-timing")]
impl Drop for Probe {
    fn drop(&mut self) {
        std::eprintln!(
            "pass {:8.2} ms  {}:{}",
            self.1.elapsed().as_secs_f64() * 1e3,
            self.0.file(),
            self.0.line()
        );
    }
}

/// A named stretch of work, for profiling: with the `pass-timing` feature it prints its
/// wall time to standard error when it ends (as `phase … ms name`); without, nothing.
pub(crate) struct Phase {
    #[cfg(feature = "pass-timing")]
    started: (&'static str, std::time::Instant),
}

impl Phase {
    #[allow(unused_variables)]
    pub(crate) fn new(name: &'static str) -> Self {
        Phase {
            #[cfg(feature = "pass-timing")]
            started: (name, std::time::Instant::now()),
        }
    }

    /// Ends the phase here rather than at the end of its scope.
    pub(crate) fn end(self) {}
}

#[cfg(feature = "pass-timing")]
impl Drop for Phase {
    fn drop(&mut self) {
        let (name, at) = self.started;
        std::eprintln!("phase {:7.2} ms  {name}", at.elapsed().as_secs_f64() * 1e3);
    }
}
