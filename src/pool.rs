//! The batch's thread pools, made to survive a `fork()`.
//!
//! A process forked from one that had started rayon's threads has none of them: the
//! child inherits the pool's bookkeeping but not its threads, so work handed to that
//! pool waits forever (Gymnasium's `AsyncVectorEnv`, `multiprocessing` and SB3's
//! `SubprocVecEnv` fork by default on Linux). So every pool here records the process
//! it was started in, and used from another process it is abandoned and started again.
//! An abandoned pool is leaked, never dropped: dropping it would signal and wait on
//! threads that do not exist in this process. rayon's global pool cannot be started
//! again, so `threads = 0` uses a pool of this module's, shared by every batch of the
//! process, instead of it.

use std::sync::{Arc, Mutex};

use crate::error::{DdmrError, Result};

/// A rayon pool and the process that started its threads.
#[derive(Debug)]
struct Started {
    /// Always `Some`; taken only to leak it in another process.
    pool: Option<rayon::ThreadPool>,
    pid: u32,
}

impl Started {
    /// `threads` worker threads (0: rayon's default, `RAYON_NUM_THREADS` or every core).
    fn new(threads: usize) -> Result<Started> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("ddmr-batch-{i}"))
            .build()
            .map_err(|e| DdmrError::config("num_threads", threads, e.to_string()))?;
        Ok(Started {
            pool: Some(pool),
            pid: std::process::id(),
        })
    }

    /// Whether its threads exist: this is the process that started them.
    fn alive(&self) -> bool {
        self.pid == std::process::id()
    }

    fn pool(&self) -> &rayon::ThreadPool {
        self.pool.as_ref().expect("a started pool holds its pool")
    }
}

impl Drop for Started {
    fn drop(&mut self) {
        if !self.alive() {
            std::mem::forget(self.pool.take());
        }
    }
}

/// The pool of `threads = 0` (every core), one per process.
static SHARED: Mutex<Option<Arc<Started>>> = Mutex::new(None);

/// The process's shared pool, started now if this process has none yet.
fn shared() -> Result<Arc<Started>> {
    // A poisoned lock only means that a start failed: the slot is still usable.
    let mut slot = SHARED.lock().unwrap_or_else(|e| e.into_inner());
    match slot.as_ref() {
        Some(p) if p.alive() => Ok(Arc::clone(p)),
        _ => {
            let p = Arc::new(Started::new(0)?);
            *slot = Some(Arc::clone(&p));
            Ok(p)
        }
    }
}

/// Where a batch's parallel work runs: `threads` = 0 on the process's shared pool (every
/// core), 1 serially on the calling thread, k > 1 on a pool of its own of k threads.
#[derive(Debug, Default)]
pub(crate) struct Pool {
    own: Option<Started>,
}

impl Pool {
    /// The pool of `threads` (its own pool is started now, so a bad count fails here).
    pub(crate) fn new(threads: usize) -> Result<Pool> {
        Ok(Pool {
            own: if threads > 1 {
                Some(Started::new(threads)?)
            } else {
                None
            },
        })
    }

    /// Runs `op` on the pool of `threads` (see [`Pool::new`]; 1 runs it here), starting
    /// the pool again first if it was started in another process.
    pub(crate) fn install<R: Send>(
        &mut self,
        threads: usize,
        op: impl FnOnce() -> R + Send,
    ) -> Result<R> {
        match threads {
            1 => Ok(op()),
            0 => Ok(shared()?.pool().install(op)),
            k => {
                if !self.own.as_ref().is_some_and(Started::alive) {
                    // Replacing the old pool drops it, which leaks it (see `Started`).
                    self.own = Some(Started::new(k)?);
                }
                Ok(self.own.as_ref().expect("just started").pool().install(op))
            }
        }
    }
}
