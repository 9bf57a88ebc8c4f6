//! Independent jobs run side by side on the cores training was given (`MATMUL_NUM_THREADS`),
//! their results handed back one by one in the jobs' order, as if they had run in turn.
//!
//! The long soaks at the end of a run drive one controller each on one core; two soaks of
//! 10 minutes at once take the wall time of one. A caller that stops at the first result it
//! likes gets the same answer as running them in turn: results after it are dropped unseen.

/// Runs `job` on every item, `width` at a time (the caller's thread runs one of each group),
/// and calls `take` with each item and its result in the items' order until `take` returns
/// true; the groups after that one are not started. Returns whether `take` stopped.
pub(crate) fn in_order<T, R>(
    items: Vec<T>,
    width: usize,
    job: impl Fn(&T) -> R + Sync,
    mut take: impl FnMut(T, R) -> bool,
) -> bool
where
    T: Sync,
    R: Send,
{
    let width = width.max(1);
    let mut items = items.into_iter().peekable();
    while items.peek().is_some() {
        let group: Vec<T> = items.by_ref().take(width).collect();
        let results = run_group(&group, &job);
        for (item, result) in group.into_iter().zip(results) {
            if take(item, result) {
                return true;
            }
        }
    }
    false
}

/// `job` on each of `group`, all but the first on threads of their own, results in order.
fn run_group<T: Sync, R: Send>(group: &[T], job: &(impl Fn(&T) -> R + Sync)) -> Vec<R> {
    let Some((first, rest)) = group.split_first() else {
        return Vec::new();
    };
    std::thread::scope(|scope| {
        let others: Vec<_> = rest.iter().map(|t| scope.spawn(move || job(t))).collect();
        let mut results = vec![job(first)];
        for handle in others {
            // A job that panicked panics here as it would have run in turn.
            results.push(
                handle
                    .join()
                    .unwrap_or_else(|e| std::panic::resume_unwind(e)),
            );
        }
        results
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn results_come_in_order_and_later_groups_do_not_start() {
        let started = AtomicUsize::new(0);
        let mut seen = Vec::new();
        let stopped = in_order(
            (0..7).collect(),
            2,
            |&i| {
                started.fetch_add(1, Ordering::SeqCst);
                // The later job of a group finishes first.
                std::thread::sleep(std::time::Duration::from_millis(if i % 2 == 0 {
                    30
                } else {
                    1
                }));
                i * 10
            },
            |i, r| {
                seen.push((i, r));
                i == 2
            },
        );
        assert!(stopped);
        assert_eq!(seen, vec![(0, 0), (1, 10), (2, 20)]);
        // Groups {0, 1} and {2, 3} ran; {4, 5} and {6} never started.
        assert_eq!(started.load(Ordering::SeqCst), 4);
    }

    #[test]
    fn one_at_a_time_and_nothing_to_do() {
        let mut seen = Vec::new();
        assert!(!in_order(
            vec![1, 2, 3],
            1,
            |&i| i + 1,
            |_, r| {
                seen.push(r);
                false
            }
        ));
        assert_eq!(seen, vec![2, 3, 4]);
        assert!(!in_order(Vec::<u8>::new(), 4, |&i| i, |_, _| true));
        // Width 0 is taken as 1.
        assert!(in_order(vec![5], 0, |&i| i, |_, r| r == 5));
    }
}
