//! The analysis's independent computations (frozen points, delays) on every core.

/// `f` of each of `xs` on the machine's cores (scoped threads, contiguous chunks), in the
/// order of `xs`: the same values as `xs.iter().map(f)`, whatever the number of cores.
pub fn par_map<T: Sync, R: Send>(xs: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(xs.len());
    if threads <= 1 {
        return xs.iter().map(f).collect();
    }
    let chunk = xs.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> =
            xs.chunks(chunk).map(|c| scope.spawn(move || c.iter().map(f).collect::<Vec<R>>())).collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_values_come_back_in_order() {
        let xs: Vec<u64> = (0..101).collect();
        assert_eq!(par_map(&xs, |x| x * x), xs.iter().map(|x| x * x).collect::<Vec<_>>());
        assert!(par_map(&[] as &[u64], |x| *x).is_empty());
    }
}
