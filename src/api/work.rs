//! Bounded work at the edge: per-call deadlines, a concurrency limit with a
//! bounded queue for the CPU-heavy RPCs, and the budget every such call
//! runs under.
//!
//! Principal types: [`WorkLimits`] (configuration: the default call
//! timeout, how many calls may work and wait at once), [`WorkLimiter`] (the
//! shared semaphore with its queued-count), [`Arrival`] (when a call's
//! headers arrived and the client's `grpc-timeout`, stamped by
//! [`stamp_arrival`] before the body is decoded), [`run_blocking`] (what
//! every CPU-heavy handler calls) and [`send_chunks`] (how StreamFlatness
//! and StreamSimulation send the answer of their job: a bounded channel,
//! within the same deadline).
//!
//! A call's deadline is `arrival + min(call_timeout, grpc-timeout)`, less
//! [`ANSWER_MARGIN`] so that the handler's own `DEADLINE_EXCEEDED` answer
//! goes out before tonic's transport-level timeout (which answers
//! `CANCELLED`) fires at the same instant. The call takes a slot of the
//! [`WorkLimiter`] (at once, or after waiting in its bounded queue until its
//! deadline; a full queue is `RESOURCE_EXHAUSTED` at once), then runs its
//! work on the blocking pool under a [`Budget`] that is a child of the
//! server's shutdown budget, with that deadline. The async handler holds a
//! [`crate::budget::CancelOnDrop`] guard: a client that goes away drops the
//! handler's future, which cancels the work; an expired deadline answers at
//! once and the work stops at its next budget check. The slot is released
//! when the work itself returns (the core stops at its next budget check:
//! up to 57-198 ms on the largest accepted plans, BENCHMARKS.md "Bounded
//! work"), not when the answer is sent.
//!
//! ```
//! use std::time::Duration;
//! use fwav::api::work::parse_grpc_timeout;
//! assert_eq!(parse_grpc_timeout("100m"), Some(Duration::from_millis(100)));
//! assert_eq!(parse_grpc_timeout("5S"), Some(Duration::from_secs(5)));
//! assert_eq!(parse_grpc_timeout("20000u"), Some(Duration::from_millis(20)));
//! assert_eq!(parse_grpc_timeout("123456789S"), None); // at most 8 digits
//! ```

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tonic::Status;

use super::{ServiceContext, status};
use crate::budget::{Budget, Interrupted};

/// The `grpc-timeout` request header.
pub const GRPC_TIMEOUT_HEADER: &str = "grpc-timeout";

/// How much before the call's deadline its handler answers
/// `DEADLINE_EXCEEDED` (and its budget expires), at most a tenth of the
/// timeout: the client's own timer fires at the deadline itself (tonic's
/// client and server timers on `grpc-timeout` answer `CANCELLED`), and the
/// server's answer must reach the client before it.
pub const ANSWER_MARGIN: Duration = Duration::from_millis(20);

/// Configuration of the bounded work (flags `--call-timeout-s`,
/// `--max-concurrent-work`, `--max-queued-work` of `fwav serve`).
#[derive(Debug, Clone, PartialEq)]
pub struct WorkLimits {
    /// Deadline of every CPU-heavy call unless the client's `grpc-timeout`
    /// is shorter.
    pub call_timeout: Duration,
    /// Most CPU-heavy calls (PlanTrajectory, EvaluateFlatness,
    /// StreamFlatness, SimulateFlight, StreamSimulation, EvaluateTracking)
    /// working at once.
    pub max_concurrent: usize,
    /// Most such calls waiting for a slot; beyond that a call is answered
    /// `RESOURCE_EXHAUSTED` at once.
    pub max_queued: usize,
}

/// The number of cores this process may use (at least 1).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

impl Default for WorkLimits {
    /// 30 s, one working call per core, two waiting per core.
    fn default() -> Self {
        Self {
            call_timeout: Duration::from_secs(30),
            max_concurrent: cores(),
            max_queued: 2 * cores(),
        }
    }
}

/// Why a call got no slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shed {
    /// Every slot is taken and the queue is full.
    Full,
    /// The call's deadline passed while it waited.
    Deadline,
}

/// At most [`WorkLimits::max_concurrent`] holders of a slot at once, at most
/// [`WorkLimits::max_queued`] waiting. Cloning shares the limiter.
#[derive(Debug, Clone)]
pub struct WorkLimiter(Arc<LimiterInner>);

#[derive(Debug)]
struct LimiterInner {
    slots: Arc<Semaphore>,
    queued: AtomicUsize,
    max_queued: usize,
    max_concurrent: usize,
}

impl Default for WorkLimiter {
    fn default() -> Self {
        Self::new(&WorkLimits::default())
    }
}

/// Decrements the queued-count when a waiter stops waiting (also when its
/// future is dropped).
struct Queued<'a>(&'a AtomicUsize);

impl Drop for Queued<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

impl WorkLimiter {
    /// A limiter for `limits` (at least one slot).
    pub fn new(limits: &WorkLimits) -> Self {
        let n = limits.max_concurrent.max(1);
        Self(Arc::new(LimiterInner {
            slots: Arc::new(Semaphore::new(n)),
            queued: AtomicUsize::new(0),
            max_queued: limits.max_queued,
            max_concurrent: n,
        }))
    }

    /// A slot at once if one is free; else a place in the queue, waiting
    /// until `deadline` at most.
    pub async fn acquire(&self, deadline: Instant) -> Result<OwnedSemaphorePermit, Shed> {
        let inner = &self.0;
        if let Ok(p) = inner.slots.clone().try_acquire_owned() {
            return Ok(p);
        }
        inner
            .queued
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |q| {
                (q < inner.max_queued).then_some(q + 1)
            })
            .map_err(|_| Shed::Full)?;
        let _queued = Queued(&inner.queued);
        match tokio::time::timeout_at(deadline.into(), inner.slots.clone().acquire_owned()).await {
            Ok(Ok(p)) => Ok(p),
            // (the semaphore is never closed)
            Ok(Err(_)) | Err(_) => Err(Shed::Deadline),
        }
    }

    /// Calls waiting for a slot now.
    pub fn queued(&self) -> usize {
        self.0.queued.load(Ordering::SeqCst)
    }

    /// Slots free now.
    pub fn available(&self) -> usize {
        self.0.slots.available_permits()
    }

    /// The number of slots.
    pub fn max_concurrent(&self) -> usize {
        self.0.max_concurrent
    }
}

/// When a call's headers arrived, and the client's `grpc-timeout` if it
/// sent a valid one. Inserted into the request's extensions by
/// [`stamp_arrival`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arrival {
    /// When the headers arrived (before the body was received and decoded).
    pub at: Instant,
    /// The client's `grpc-timeout`.
    pub client_timeout: Option<Duration>,
}

impl Arrival {
    /// The arrival of a request: its [`Arrival`] extension, else now with
    /// the request's `grpc-timeout` header.
    pub fn of<T>(request: &tonic::Request<T>) -> Self {
        if let Some(a) = request.extensions().get::<Arrival>() {
            return *a;
        }
        Self::from_metadata(request.metadata())
    }

    /// Now, with the `grpc-timeout` of `metadata`.
    pub fn from_metadata(metadata: &tonic::metadata::MetadataMap) -> Self {
        Self {
            at: Instant::now(),
            client_timeout: metadata
                .get(GRPC_TIMEOUT_HEADER)
                .and_then(|v| v.to_str().ok())
                .and_then(parse_grpc_timeout),
        }
    }

    /// The call's deadline: `at + min(call_timeout, client timeout)`, less
    /// [`ANSWER_MARGIN`] (but not before `at`).
    pub fn deadline(&self, call_timeout: Duration) -> Instant {
        let t = self
            .client_timeout
            .map_or(call_timeout, |c| c.min(call_timeout));
        self.at + t.saturating_sub(ANSWER_MARGIN.min(t / 10))
    }
}

/// A tonic interceptor that stamps every request with its [`Arrival`]
/// (runs when the headers arrive, before the body is decoded).
pub fn stamp_arrival(mut request: tonic::Request<()>) -> Result<tonic::Request<()>, Status> {
    let a = Arrival::from_metadata(request.metadata());
    request.extensions_mut().insert(a);
    Ok(request)
}

/// Parses a `grpc-timeout` value (gRPC over HTTP/2: at most 8 digits and a
/// unit `H`, `M`, `S`, `m`, `u` or `n`); `None` when malformed.
pub fn parse_grpc_timeout(v: &str) -> Option<Duration> {
    let unit = v.chars().last()?;
    let digits = &v[..v.len() - unit.len_utf8()];
    if digits.is_empty() || digits.len() > 8 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let n: u64 = digits.parse().ok()?;
    Some(match unit {
        'H' => Duration::from_secs(n * 3600),
        'M' => Duration::from_secs(n * 60),
        'S' => Duration::from_secs(n),
        'm' => Duration::from_millis(n),
        'u' => Duration::from_micros(n),
        'n' => Duration::from_nanos(n),
        _ => return None,
    })
}

/// `reason` label of `fwav_calls_cancelled_total`.
fn reason(i: Interrupted) -> &'static str {
    match i {
        Interrupted::DeadlineExceeded => "deadline",
        Interrupted::Cancelled => "cancelled",
    }
}

fn count_interrupted(rpc: &'static str, i: Interrupted) {
    ::metrics::counter!("fwav_calls_cancelled_total", "rpc" => rpc, "reason" => reason(i))
        .increment(1);
}

/// Counts a cancellation when dropped armed (the client went away while
/// the handler waited).
struct CountDrop(Option<&'static str>);

impl Drop for CountDrop {
    fn drop(&mut self) {
        if let Some(rpc) = self.0.take() {
            count_interrupted(rpc, Interrupted::Cancelled);
        }
    }
}

/// Runs one CPU-heavy call: takes a [`WorkLimiter`] slot (or answers
/// `RESOURCE_EXHAUSTED` / `DEADLINE_EXCEEDED`), runs `work` on the blocking
/// pool under a budget with the call's deadline (a child of the server's
/// shutdown budget), cancels it if this future is dropped, and answers
/// `DEADLINE_EXCEEDED` as soon as the deadline passes. `rpc` is the fully
/// qualified method name (the metrics' `rpc` label).
pub async fn run_blocking<T, F>(
    ctx: &ServiceContext,
    rpc: &'static str,
    arrival: Arrival,
    work: F,
) -> Result<T, Status>
where
    T: Send + 'static,
    F: FnOnce(&Budget) -> Result<T, Status> + Send + 'static,
{
    let deadline = arrival.deadline(ctx.work.call_timeout);
    let mut count_drop = CountDrop(Some(rpc));
    let permit = match ctx.limiter.acquire(deadline).await {
        Ok(p) => p,
        Err(Shed::Full) => {
            count_drop.0 = None;
            ::metrics::counter!("fwav_calls_shed_total", "rpc" => rpc).increment(1);
            return Err(status::exhausted(&format!(
                "{rpc}: all {} work slots are busy and {} calls already wait; retry later",
                ctx.limiter.max_concurrent(),
                ctx.work.max_queued
            )));
        }
        Err(Shed::Deadline) => {
            count_drop.0 = None;
            count_interrupted(rpc, Interrupted::DeadlineExceeded);
            return Err(deadline_status(arrival, deadline));
        }
    };
    let (budget, canceller) = ctx.shutdown.work_budget().child(Some(deadline));
    let _cancel = canceller.on_drop();
    let handle = tokio::task::spawn_blocking(move || {
        let _slot = permit;
        work(&budget)
    });
    let out = tokio::time::timeout_at(deadline.into(), handle).await;
    count_drop.0 = None;
    let result = match out {
        Err(_elapsed) => Err(Interrupted::DeadlineExceeded.into()),
        Ok(Err(join)) => Err(status::internal(&format!("{rpc}: worker failed: {join}"))),
        Ok(Ok(r)) => r,
    };
    result.map_err(|s| match s.code() {
        tonic::Code::DeadlineExceeded => {
            count_interrupted(rpc, Interrupted::DeadlineExceeded);
            deadline_status(arrival, deadline)
        }
        tonic::Code::Cancelled => {
            count_interrupted(rpc, Interrupted::Cancelled);
            s
        }
        _ => s,
    })
}

/// How many stream messages a StreamFlatness or StreamSimulation producer
/// may have queued ahead of the transport: a slow reader holds it back.
pub const CHUNK_QUEUE: usize = 2;

/// A server stream of `items` in messages of at most `per_chunk` items
/// (`make(first_index, items)`), then `end.0` (the summary), then (when
/// given) `end.1` as the stream's trailing metadata. The messages are made one at a time
/// by a task writing to a bounded channel of [`CHUNK_QUEUE`] messages: a
/// slow reader holds it back, a reader that goes away (the stream is
/// dropped) ends it and frees `items`. The call's deadline (as for its
/// work: [`Arrival::deadline`]) bounds the whole stream: past it the stream
/// ends with `DEADLINE_EXCEEDED` (`CALL_DEADLINE`) instead of the rest.
pub fn send_chunks<S, M, F>(
    ctx: &ServiceContext,
    rpc: &'static str,
    arrival: Arrival,
    items: Vec<S>,
    per_chunk: usize,
    make: F,
    end: (M, Option<tonic::metadata::MetadataMap>),
) -> futures::stream::BoxStream<'static, Result<M, Status>>
where
    S: Send + 'static,
    M: Send + 'static,
    F: Fn(u64, &[S]) -> M + Send + 'static,
{
    use futures::StreamExt;
    let (last, trailer) = end;
    let deadline = arrival.deadline(ctx.work.call_timeout);
    let (tx, rx) = tokio::sync::mpsc::channel::<M>(CHUNK_QUEUE);
    let (end_tx, end_rx) = tokio::sync::oneshot::channel::<Status>();
    let per_chunk = per_chunk.max(1);
    tokio::spawn(async move {
        let mut first = 0;
        let mut last = Some(last);
        loop {
            let m = if first < items.len() {
                let end = (first + per_chunk).min(items.len());
                let m = make(first as u64, &items[first..end]);
                first = end;
                m
            } else if let Some(m) = last.take() {
                m
            } else {
                break;
            };
            match tokio::time::timeout_at(deadline.into(), tx.send(m)).await {
                Ok(Ok(())) => {}
                // the reader went away
                Ok(Err(_)) => {
                    count_interrupted(rpc, Interrupted::Cancelled);
                    return;
                }
                Err(_elapsed) => {
                    count_interrupted(rpc, Interrupted::DeadlineExceeded);
                    let _ = end_tx.send(deadline_status(arrival, deadline));
                    return;
                }
            }
        }
        if let Some(md) = trailer {
            let _ = end_tx.send(status::ok_trailers(md));
        }
    });
    let end = futures::stream::once(end_rx).filter_map(|r| async move { r.ok().map(Err) });
    tokio_stream::wrappers::ReceiverStream::new(rx)
        .map(Ok)
        .chain(end)
        .boxed()
}

fn deadline_status(arrival: Arrival, deadline: Instant) -> Status {
    status::call_deadline(format!(
        "deadline of {} ms exceeded (the shorter of the server's call timeout and the client's grpc-timeout)",
        deadline.saturating_duration_since(arrival.at).as_millis()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grpc_timeout_units_and_malformed_values() {
        assert_eq!(parse_grpc_timeout("1H"), Some(Duration::from_secs(3600)));
        assert_eq!(parse_grpc_timeout("2M"), Some(Duration::from_secs(120)));
        assert_eq!(parse_grpc_timeout("7n"), Some(Duration::from_nanos(7)));
        assert_eq!(
            parse_grpc_timeout("99999999m"),
            Some(Duration::from_millis(99_999_999))
        );
        for bad in [
            "",
            "m",
            "10",
            "10x",
            "-1S",
            "1.5S",
            "123456789m",
            "1 S",
            "5é",
        ] {
            assert_eq!(parse_grpc_timeout(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn deadline_is_the_shorter_timeout_less_the_margin() {
        let at = Instant::now();
        let a = Arrival {
            at,
            client_timeout: Some(Duration::from_millis(100)),
        };
        assert_eq!(
            a.deadline(Duration::from_secs(30)),
            at + Duration::from_millis(90)
        );
        let long = Arrival {
            at,
            client_timeout: Some(Duration::from_secs(5)),
        };
        assert_eq!(
            long.deadline(Duration::from_secs(30)),
            at + Duration::from_millis(4980)
        );
        assert_eq!(
            a.deadline(Duration::from_millis(20)),
            at + Duration::from_millis(18)
        );
        let none = Arrival {
            at,
            client_timeout: None,
        };
        assert_eq!(
            none.deadline(Duration::from_secs(1)),
            at + Duration::from_millis(980)
        );
        let zero = Arrival {
            at,
            client_timeout: Some(Duration::ZERO),
        };
        assert_eq!(zero.deadline(Duration::from_secs(1)), at);
    }

    #[tokio::test]
    async fn limiter_queues_up_to_its_bound_then_sheds() {
        let l = WorkLimiter::new(&WorkLimits {
            call_timeout: Duration::from_secs(1),
            max_concurrent: 1,
            max_queued: 1,
        });
        let far = Instant::now() + Duration::from_secs(10);
        let p = l.acquire(far).await.unwrap();
        let l2 = l.clone();
        let waiter = tokio::spawn(async move { l2.acquire(far).await.map(drop) });
        while l.queued() == 0 {
            tokio::task::yield_now().await;
        }
        assert_eq!(l.acquire(far).await.unwrap_err(), Shed::Full);
        drop(p);
        waiter.await.unwrap().unwrap();
        assert_eq!(l.queued(), 0);
        assert_eq!(l.available(), 1);
        // a waiter gives up at its deadline
        let _p = l.acquire(far).await.unwrap();
        let soon = Instant::now() + Duration::from_millis(20);
        assert_eq!(l.acquire(soon).await.unwrap_err(), Shed::Deadline);
        assert_eq!(l.queued(), 0);
    }
}
