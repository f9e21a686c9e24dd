//! The worker pools renders run on: one rayon pool per requested thread count, made on first
//! use and kept, so a render call wakes existing workers instead of starting threads.

use std::sync::{Arc, Mutex, OnceLock};

/// The rayon pool of `threads` workers (0 = one per core), made on first use and kept per size;
/// `None` when no threads could be started.
fn pool(threads: usize) -> Option<Arc<rayon::ThreadPool>> {
    type Pools = Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>>;
    static POOLS: OnceLock<Pools> = OnceLock::new();
    let mut pools = POOLS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some((_, p)) = pools.iter().find(|(n, _)| *n == threads) {
        return Some(p.clone());
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("phongtrace-{i}"))
        .build()
        .map(Arc::new)
        .ok()?;
    pools.push((threads, p.clone()));
    Some(p)
}

/// Runs `f` on the pool of `threads` workers (0 = one per core) and waits for it; on the
/// caller's thread if no threads could be started.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    match pool(threads) {
        Some(p) => p.install(f),
        None => f(),
    }
}

/// Starts `f` on a worker of the pool of `threads` workers and returns at once (on a thread of
/// its own if no pool could be started). Inside `f`, `with_threads(threads, ..)` runs in place:
/// a render started this way wakes one worker, not a thread that then wakes the pool.
pub fn spawn_on_threads(threads: usize, f: impl FnOnce() + Send + 'static) {
    match pool(threads) {
        Some(p) => p.spawn(f),
        None => {
            std::thread::spawn(f);
        }
    }
}
