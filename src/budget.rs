//! Work budgets: a deadline and a cancellation flag that long computations
//! (the planner's SCP loop and QP iterations, the flatness sampler, the
//! simulator) check often, so that an expired or abandoned call stops
//! promptly and frees its memory.
//!
//! Principal types: [`Budget`] (cheap to clone; what the core checks),
//! [`Canceller`] (the handle that cancels it), [`CancelOnDrop`] (cancels when
//! dropped: hold one in an RPC handler's future, and a client that goes away
//! cancels the work), and [`Interrupted`] (why the work stopped).
//!
//! A budget may have a parent ([`Budget::child`]): cancelling the parent
//! (e.g. the server's "shutdown grace has ended" budget) interrupts every
//! child. The earlier of a child's and its parent's deadlines applies.
//!
//! Time is the monotonic clock ([`std::time::Instant`]); no unit conversions.
//!
//! For measurements, [`GapProbe`] records the longest stretch between two
//! checks on one thread (the bound on how late work can stop).
//!
//! ```
//! use std::time::{Duration, Instant};
//! use fwav::budget::{Budget, Interrupted};
//!
//! let (budget, canceller) = Budget::new(Some(Instant::now() + Duration::from_secs(60)));
//! assert!(budget.check().is_ok());
//! canceller.cancel();
//! assert_eq!(budget.check(), Err(Interrupted::Cancelled));
//!
//! let expired = Budget::unlimited().with_deadline(Instant::now());
//! assert_eq!(expired.check(), Err(Interrupted::DeadlineExceeded));
//! ```

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use thiserror::Error;

/// Why a budgeted computation stopped before finishing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum Interrupted {
    /// The work was cancelled (the caller went away, or the server is
    /// stopping and its grace period has ended).
    #[error("cancelled")]
    Cancelled,
    /// The deadline passed.
    #[error("deadline exceeded")]
    DeadlineExceeded,
}

#[derive(Debug, Default)]
struct Flag {
    cancelled: AtomicBool,
    parent: Option<Arc<Flag>>,
}

impl Flag {
    fn is_cancelled(&self) -> bool {
        let mut f = self;
        loop {
            if f.cancelled.load(Ordering::Relaxed) {
                return true;
            }
            match &f.parent {
                Some(p) => f = p,
                None => return false,
            }
        }
    }
}

/// A deadline and a cancellation flag. Cloning shares the flag.
///
/// [`Budget::unlimited`] (also `Default`) never interrupts.
#[derive(Debug, Clone, Default)]
pub struct Budget {
    flag: Option<Arc<Flag>>,
    deadline: Option<Instant>,
}

/// Cancels the [`Budget`] it was made with (and every child of it).
#[derive(Debug, Clone)]
pub struct Canceller(Arc<Flag>);

impl Canceller {
    /// Cancels the budget (idempotent).
    pub fn cancel(&self) {
        self.0.cancelled.store(true, Ordering::Relaxed);
    }

    /// Whether [`Canceller::cancel`] was called (on this flag itself).
    pub fn is_cancelled(&self) -> bool {
        self.0.cancelled.load(Ordering::Relaxed)
    }

    /// A guard that cancels the budget when it is dropped, unless disarmed.
    pub fn on_drop(self) -> CancelOnDrop {
        CancelOnDrop(Some(self))
    }
}

/// Cancels its budget when dropped (see [`Canceller::on_drop`]).
#[derive(Debug)]
pub struct CancelOnDrop(Option<Canceller>);

impl CancelOnDrop {
    /// Drops the guard without cancelling.
    pub fn disarm(mut self) {
        self.0 = None;
    }
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        if let Some(c) = self.0.take() {
            c.cancel();
        }
    }
}

impl Budget {
    /// A budget that never interrupts.
    pub fn unlimited() -> Self {
        Self::default()
    }

    /// A fresh budget with an optional deadline, and its canceller.
    pub fn new(deadline: Option<Instant>) -> (Self, Canceller) {
        let flag = Arc::new(Flag::default());
        (
            Self {
                flag: Some(flag.clone()),
                deadline,
            },
            Canceller(flag),
        )
    }

    /// A child budget: interrupted when this one is, or when its own
    /// canceller fires; its deadline is the earlier of `deadline` and this
    /// budget's.
    pub fn child(&self, deadline: Option<Instant>) -> (Self, Canceller) {
        let flag = Arc::new(Flag {
            cancelled: AtomicBool::new(false),
            parent: self.flag.clone(),
        });
        (
            Self {
                flag: Some(flag.clone()),
                deadline: earlier(self.deadline, deadline),
            },
            Canceller(flag),
        )
    }

    /// The same budget with its deadline moved to `deadline` if that is earlier.
    #[must_use]
    pub fn with_deadline(&self, deadline: Instant) -> Self {
        Self {
            flag: self.flag.clone(),
            deadline: earlier(self.deadline, Some(deadline)),
        }
    }

    /// The deadline, if any.
    pub fn deadline(&self) -> Option<Instant> {
        self.deadline
    }

    /// Time left before the deadline (zero once passed); `None` without one.
    pub fn remaining(&self) -> Option<Duration> {
        self.deadline
            .map(|d| d.saturating_duration_since(Instant::now()))
    }

    /// Whether the budget is cancelled (without reading the clock).
    pub fn is_cancelled(&self) -> bool {
        self.flag.as_ref().is_some_and(|f| f.is_cancelled())
    }

    /// `Ok` while work may go on; otherwise why it must stop. Cancellation
    /// is reported before an expired deadline. Costs one atomic load per
    /// ancestor and, with a deadline, one clock read: call it per
    /// iteration of an outer loop, not per flop.
    pub fn check(&self) -> Result<(), Interrupted> {
        probe_tick();
        if self.is_cancelled() {
            return Err(Interrupted::Cancelled);
        }
        match self.deadline {
            Some(d) if Instant::now() >= d => Err(Interrupted::DeadlineExceeded),
            _ => Ok(()),
        }
    }
}

fn earlier(a: Option<Instant>, b: Option<Instant>) -> Option<Instant> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, None) => a,
        (None, b) => b,
    }
}

/// What a [`GapProbe`] has recorded on its thread.
#[derive(Clone, Copy)]
struct ProbeState {
    clock: fn() -> Duration,
    last: Duration,
    longest: Duration,
}

thread_local! {
    static PROBE: std::cell::Cell<Option<ProbeState>> = const { std::cell::Cell::new(None) };
}

/// Called by every [`Budget::check`]: one thread-local read when no probe
/// is running.
fn probe_tick() {
    let _ = PROBE.try_with(|p| {
        if let Some(mut s) = p.get() {
            let now = (s.clock)();
            s.longest = s.longest.max(now.saturating_sub(s.last));
            s.last = now;
            p.set(Some(s));
        }
    });
}

/// A measurement aid: while it lives, every [`Budget::check`] on the
/// thread that started it records the time since the previous check (or
/// since the start), by a clock the caller gives; [`GapProbe::longest`] is
/// the longest such stretch, so an upper bound on how long after a
/// cancellation the work on this thread could have gone on (plus the
/// stretch after the last check). With a thread CPU-time clock the figure
/// leaves out time the scheduler gave to other processes.
/// `tests/it/bounded_work.rs` (`stop_latency`) uses it.
///
/// ```
/// use std::time::{Duration, Instant};
/// use fwav::budget::{Budget, GapProbe};
///
/// fn wall() -> Duration {
///     static T0: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
///     T0.get_or_init(Instant::now).elapsed()
/// }
/// let probe = GapProbe::start(wall);
/// let b = Budget::unlimited();
/// b.check().unwrap();
/// std::thread::sleep(Duration::from_millis(20));
/// b.check().unwrap();
/// assert!(probe.longest() >= Duration::from_millis(20));
/// ```
#[derive(Debug)]
pub struct GapProbe {
    // Bound to the thread that started it (the state is thread-local).
    _thread: std::marker::PhantomData<*const ()>,
}

impl GapProbe {
    /// Starts recording on this thread (replacing a running probe's
    /// record); `clock` is read at the start and at every check.
    pub fn start(clock: fn() -> Duration) -> Self {
        PROBE.with(|p| {
            p.set(Some(ProbeState {
                clock,
                last: clock(),
                longest: Duration::ZERO,
            }))
        });
        Self {
            _thread: std::marker::PhantomData,
        }
    }

    /// The longest stretch between two checks so far (zero before the
    /// first check).
    pub fn longest(&self) -> Duration {
        PROBE.with(|p| p.get().map_or(Duration::ZERO, |s| s.longest))
    }
}

impl Drop for GapProbe {
    fn drop(&mut self) {
        let _ = PROBE.try_with(|p| p.set(None));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unlimited_never_interrupts() {
        let b = Budget::unlimited();
        assert_eq!(b.check(), Ok(()));
        assert!(b.remaining().is_none());
    }

    #[test]
    fn parent_cancellation_reaches_children_not_the_reverse() {
        let (parent, pc) = Budget::new(None);
        let (child, cc) = parent.child(None);
        cc.cancel();
        assert_eq!(child.check(), Err(Interrupted::Cancelled));
        assert_eq!(parent.check(), Ok(()));
        let (child2, _c2) = parent.child(None);
        assert_eq!(child2.check(), Ok(()));
        pc.cancel();
        assert_eq!(child2.check(), Err(Interrupted::Cancelled));
    }

    #[test]
    fn earlier_deadline_wins() {
        let now = Instant::now();
        let far = now + Duration::from_secs(100);
        let (parent, _p) = Budget::new(Some(far));
        let (child, _c) = parent.child(Some(now));
        assert_eq!(child.deadline(), Some(now));
        assert_eq!(child.check(), Err(Interrupted::DeadlineExceeded));
        let (late_child, _c) = parent.child(Some(far + Duration::from_secs(1)));
        assert_eq!(late_child.deadline(), Some(far));
        assert_eq!(
            parent
                .with_deadline(far + Duration::from_secs(5))
                .deadline(),
            Some(far)
        );
    }

    #[test]
    fn drop_guard_cancels_unless_disarmed() {
        let (b, c) = Budget::new(None);
        drop(c.clone().on_drop());
        assert_eq!(b.check(), Err(Interrupted::Cancelled));
        let (b2, c2) = Budget::new(None);
        c2.on_drop().disarm();
        assert_eq!(b2.check(), Ok(()));
    }

    thread_local! {
        static FAKE: std::cell::Cell<Duration> = const { std::cell::Cell::new(Duration::ZERO) };
    }
    fn fake() -> Duration {
        FAKE.with(|f| f.get())
    }
    fn advance(ms: u64) {
        FAKE.with(|f| f.set(f.get() + Duration::from_millis(ms)));
    }

    #[test]
    fn the_probe_keeps_the_longest_stretch_between_checks_on_its_thread() {
        let b = Budget::unlimited();
        b.check().unwrap(); // no probe yet: nothing recorded
        let probe = GapProbe::start(fake);
        assert_eq!(probe.longest(), Duration::ZERO);
        advance(5);
        b.check().unwrap(); // 5 since the start
        advance(30);
        b.check().unwrap(); // 30
        advance(10);
        b.check().unwrap(); // 10
        assert_eq!(probe.longest(), Duration::from_millis(30));
        // another thread's checks are not this probe's
        std::thread::spawn(|| {
            std::thread::sleep(Duration::from_millis(50));
            Budget::unlimited().check().unwrap();
        })
        .join()
        .unwrap();
        assert_eq!(probe.longest(), Duration::from_millis(30));
        drop(probe);
        advance(100);
        b.check().unwrap();
        let again = GapProbe::start(fake);
        advance(1);
        b.check().unwrap();
        assert_eq!(
            again.longest(),
            Duration::from_millis(1),
            "a new probe starts afresh"
        );
    }
}
