//! Accepted connections. [`PrefaceGuard`] wraps every accepted TCP stream
//! and closes
//! - a connection that does not send its first [`PREFACE_BYTES`] bytes
//!   within a timeout (hyper and tonic have no such timeout: a client that
//!   connects and sends nothing would otherwise hold a socket and a task
//!   forever), and
//! - an idle connection: one that has had no open gRPC stream (no call in
//!   flight, no open TrackControl stream) for the idle timeout.
//!
//! Idleness is counted in streams, not bytes: HTTP/2 keepalive pings (and
//! their acknowledgements) are connection traffic, not calls, and under TLS
//! the guard sees only encrypted bytes. Each guard registers a
//! [`ConnActivity`] record in the server's [`Connections`] under the
//! connection's address pair; the [`ActivityLayer`] (a tower layer around
//! every service) finds the record of each request's connection from its
//! `TcpConnectInfo` (plain or inside `TlsConnectInfo`) and holds an
//! [`OpenStream`] from the call's start until its response body ends or is
//! dropped.
//!
//! Closing is a failed read (`TimedOut`): hyper drops the connection (no
//! GOAWAY). The guard only decides when its socket has nothing left to read
//! and confirms on the next poll, after hyper has dispatched any request
//! it had just read, so a call that has arrived is never cut.
//!
//! Principal types: [`PrefaceGuard`], [`ConnActivity`], [`ActivityLayer`].

use std::collections::HashMap;
use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::task::{Context, Poll};
use std::time::Duration;

use http_body::{Body, Frame, SizeHint};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;
use tokio::time::{Instant, Sleep};
use tonic::transport::server::{Connected, TcpConnectInfo, TlsConnectInfo};

/// Length of the HTTP/2 client connection preface
/// (`PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n`); a TLS ClientHello is longer.
pub const PREFACE_BYTES: usize = 24;

/// Counter: connections the server closed, by `reason` (`preface`, `idle`).
pub const CONNECTIONS_CLOSED_TOTAL: &str = "fwav_connections_closed_total";

/// The activity of one connection: how many gRPC streams are open on it
/// and when that number last changed.
///
/// ```
/// use std::time::Duration;
/// use fwav::server::conn::ConnActivity;
/// let a = std::sync::Arc::new(ConnActivity::new());
/// let t = Duration::from_secs(1);
/// assert!(a.idle_deadline(t).is_some());
/// let call = a.stream_opened();
/// assert_eq!(a.open_streams(), 1);
/// assert_eq!(a.idle_deadline(t), None);
/// drop(call);
/// assert_eq!(a.open_streams(), 0);
/// assert!(a.idle_deadline(t).is_some());
/// ```
#[derive(Debug)]
pub struct ConnActivity {
    born: Instant,
    open: AtomicUsize,
    /// Nanoseconds from `born` to the last change of `open`.
    last_change_ns: AtomicU64,
}

impl Default for ConnActivity {
    fn default() -> Self {
        Self::new()
    }
}

impl ConnActivity {
    /// A record of a connection accepted now, with no stream open.
    pub fn new() -> Self {
        Self {
            born: Instant::now(),
            open: AtomicUsize::new(0),
            last_change_ns: AtomicU64::new(0),
        }
    }

    /// Counts a stream as open until the returned value is dropped.
    pub fn stream_opened(self: &Arc<Self>) -> OpenStream {
        self.open.fetch_add(1, Ordering::SeqCst);
        self.touch();
        OpenStream(self.clone())
    }

    /// Streams open now.
    pub fn open_streams(&self) -> usize {
        self.open.load(Ordering::SeqCst)
    }

    /// When the connection becomes idle for `timeout`: `None` while a
    /// stream is open, else the last change of the open streams (or the
    /// accept) plus `timeout`.
    pub fn idle_deadline(&self, timeout: Duration) -> Option<Instant> {
        if self.open_streams() > 0 {
            return None;
        }
        let since = Duration::from_nanos(self.last_change_ns.load(Ordering::SeqCst));
        Some(self.born + since + timeout)
    }

    fn touch(&self) {
        let ns = u64::try_from(self.born.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.last_change_ns.fetch_max(ns, Ordering::SeqCst);
    }
}

/// One open stream of a connection (see [`ConnActivity::stream_opened`]);
/// dropping it closes the stream in the count.
#[derive(Debug)]
pub struct OpenStream(Arc<ConnActivity>);

impl Drop for OpenStream {
    fn drop(&mut self) {
        self.0.touch();
        self.0.open.fetch_sub(1, Ordering::SeqCst);
    }
}

/// A connection's address pair (local, remote): the key of [`Connections`].
type ConnKey = (SocketAddr, SocketAddr);

/// The activity records of one server's open connections, by address pair.
#[derive(Debug, Default)]
pub struct Connections {
    map: Mutex<HashMap<ConnKey, Arc<ConnActivity>>>,
}

impl Connections {
    /// A shared, empty registry.
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }

    /// Connections registered now.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether no connection is registered.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<ConnKey, Arc<ConnActivity>>> {
        self.map.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn register(self: &Arc<Self>, key: ConnKey, activity: Arc<ConnActivity>) -> Registration {
        self.lock().insert(key, activity.clone());
        Registration {
            registry: self.clone(),
            key,
            activity,
        }
    }

    /// The record of the connection with this address pair.
    fn get(&self, key: &ConnKey) -> Option<Arc<ConnActivity>> {
        self.lock().get(key).cloned()
    }

    /// The record of the connection a request came on, if registered.
    pub fn for_request<B>(&self, request: &http::Request<B>) -> Option<Arc<ConnActivity>> {
        let ext = request.extensions();
        let info = ext.get::<TcpConnectInfo>().or_else(|| {
            ext.get::<TlsConnectInfo<TcpConnectInfo>>()
                .map(|i| i.get_ref())
        })?;
        self.get(&(info.local_addr()?, info.remote_addr()?))
    }
}

/// A record's place in the registry; removes it on drop (unless another
/// connection with the same addresses has replaced it).
#[derive(Debug)]
struct Registration {
    registry: Arc<Connections>,
    key: ConnKey,
    activity: Arc<ConnActivity>,
}

impl Drop for Registration {
    fn drop(&mut self) {
        let mut map = self.registry.lock();
        if map
            .get(&self.key)
            .is_some_and(|a| Arc::ptr_eq(a, &self.activity))
        {
            map.remove(&self.key);
        }
    }
}

/// The idle timer of a guarded connection.
#[derive(Debug)]
struct IdleTimer {
    timeout: Duration,
    sleep: Pin<Box<Sleep>>,
    registration: Registration,
    /// The timer fired on an idle connection; close on the next poll that
    /// confirms it.
    confirming: bool,
}

/// A TCP stream that fails its reads with `TimedOut` when fewer than
/// [`PREFACE_BYTES`] bytes arrived within the preface timeout from the
/// accept, or (with an idle timeout) when no gRPC stream has been open on
/// it for the idle timeout; otherwise it is the plain stream. Its
/// connection info is tonic's [`TcpConnectInfo`], so `Request::remote_addr`
/// works as usual (also under TLS).
#[derive(Debug)]
pub struct PrefaceGuard {
    inner: TcpStream,
    received: usize,
    deadline: Option<Pin<Box<Sleep>>>,
    idle: Option<IdleTimer>,
}

impl PrefaceGuard {
    /// Guards `inner` with the preface `timeout` from now (no idle timeout).
    pub fn new(inner: TcpStream, timeout: Duration) -> Self {
        Self {
            inner,
            received: 0,
            deadline: Some(Box::pin(tokio::time::sleep(timeout))),
            idle: None,
        }
    }

    /// Also closes the connection after `idle_timeout` without an open
    /// stream (`None`: never), registering its activity in `connections`
    /// (where [`ActivityLayer`] counts its streams). A socket without
    /// addresses is not registered and gets no idle timeout.
    pub fn with_idle_timeout(
        mut self,
        idle_timeout: Option<Duration>,
        connections: &Arc<Connections>,
    ) -> Self {
        let (Some(timeout), Ok(local), Ok(remote)) = (
            idle_timeout,
            self.inner.local_addr(),
            self.inner.peer_addr(),
        ) else {
            self.idle = None;
            return self;
        };
        let activity = Arc::new(ConnActivity::new());
        let registration = connections.register((local, remote), activity);
        self.idle = Some(IdleTimer {
            timeout,
            sleep: Box::pin(tokio::time::sleep(timeout)),
            registration,
            confirming: false,
        });
        self
    }

    /// The activity record of this connection, if it has an idle timeout.
    pub fn activity(&self) -> Option<&Arc<ConnActivity>> {
        self.idle.as_ref().map(|i| &i.registration.activity)
    }
}

impl IdleTimer {
    /// Polls the timer (registering the waker); `true` when the connection
    /// is to be closed.
    fn poll_idle(&mut self, cx: &mut Context<'_>) -> bool {
        let activity = &self.registration.activity;
        if self.confirming {
            self.confirming = false;
            if activity
                .idle_deadline(self.timeout)
                .is_some_and(|d| d <= Instant::now())
            {
                return true;
            }
        }
        while self.sleep.as_mut().poll(cx).is_ready() {
            let now = Instant::now();
            match activity.idle_deadline(self.timeout) {
                None => self.sleep.as_mut().reset(now + self.timeout),
                Some(d) if d > now => self.sleep.as_mut().reset(d),
                Some(_) => {
                    // Looks idle: confirm on the next poll, after hyper has
                    // dispatched any request it read in this one.
                    self.confirming = true;
                    self.sleep.as_mut().reset(now + self.timeout);
                    cx.waker().wake_by_ref();
                    return false;
                }
            }
        }
        false
    }
}

impl Connected for PrefaceGuard {
    type ConnectInfo = TcpConnectInfo;

    fn connect_info(&self) -> Self::ConnectInfo {
        self.inner.connect_info()
    }
}

impl AsyncRead for PrefaceGuard {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let before = buf.filled().len();
        let r = Pin::new(&mut this.inner).poll_read(cx, buf);
        if let Some(deadline) = this.deadline.as_mut() {
            if let Poll::Ready(Ok(())) = &r {
                this.received += buf.filled().len() - before;
                if this.received >= PREFACE_BYTES {
                    this.deadline = None;
                    return r;
                }
            }
            if r.is_pending() && deadline.as_mut().poll(cx).is_ready() {
                tracing::debug!("connection closed: no preface within the timeout");
                ::metrics::counter!(CONNECTIONS_CLOSED_TOTAL, "reason" => "preface").increment(1);
                return Poll::Ready(Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "no HTTP/2 preface within the timeout",
                )));
            }
        }
        if r.is_pending()
            && let Some(idle) = this.idle.as_mut()
            && idle.poll_idle(cx)
        {
            tracing::debug!(timeout = ?idle.timeout, "connection closed: idle");
            ::metrics::counter!(CONNECTIONS_CLOSED_TOTAL, "reason" => "idle").increment(1);
            return Poll::Ready(Err(io::Error::new(
                io::ErrorKind::TimedOut,
                "connection idle (no open stream) for the idle timeout",
            )));
        }
        r
    }
}

impl AsyncWrite for PrefaceGuard {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.get_mut().inner).poll_write(cx, buf)
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.get_mut().inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

/// The tower layer that counts each call as an open stream of its
/// connection (see the module docs), from the call's start until its
/// response body ends or is dropped. Requests of unregistered connections
/// pass untouched.
#[derive(Debug, Clone)]
pub struct ActivityLayer {
    connections: Arc<Connections>,
}

impl ActivityLayer {
    /// A layer over this server's registry.
    pub fn new(connections: Arc<Connections>) -> Self {
        Self { connections }
    }
}

impl<S> tower::Layer<S> for ActivityLayer {
    type Service = Activity<S>;

    fn layer(&self, inner: S) -> Self::Service {
        Activity {
            inner,
            connections: self.connections.clone(),
        }
    }
}

/// The service made by [`ActivityLayer`].
#[derive(Debug, Clone)]
pub struct Activity<S> {
    inner: S,
    connections: Arc<Connections>,
}

impl<S, ReqBody, ResBody> tower::Service<http::Request<ReqBody>> for Activity<S>
where
    S: tower::Service<http::Request<ReqBody>, Response = http::Response<ResBody>>,
    S::Future: Send + 'static,
    S::Error: Send + 'static,
    ResBody: Body + Send + 'static,
{
    type Response = http::Response<ActiveBody<ResBody>>;
    type Error = S::Error;
    type Future = Pin<Box<dyn Future<Output = Result<Self::Response, S::Error>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, request: http::Request<ReqBody>) -> Self::Future {
        let open = self
            .connections
            .for_request(&request)
            .map(|a| a.stream_opened());
        let future = self.inner.call(request);
        Box::pin(async move {
            let response = future.await?;
            let open = if response.body().is_end_stream() {
                None
            } else {
                open
            };
            Ok(response.map(|body| ActiveBody {
                inner: Box::pin(body),
                open,
            }))
        })
    }
}

/// A response body that holds its connection's [`OpenStream`] until it
/// ends (or is dropped).
#[derive(Debug)]
pub struct ActiveBody<B> {
    inner: Pin<Box<B>>,
    open: Option<OpenStream>,
}

impl<B: Body> Body for ActiveBody<B> {
    type Data = B::Data;
    type Error = B::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Self::Data>, Self::Error>>> {
        let this = &mut *self;
        let frame = std::task::ready!(this.inner.as_mut().poll_frame(cx));
        match &frame {
            Some(Ok(f)) if !f.is_trailers() => {}
            _ => this.open = None,
        }
        Poll::Ready(frame)
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn activity_counts_streams_and_dates_the_last_change() {
        let t = Duration::from_secs(10);
        let ms = Duration::from_millis;
        let before = Instant::now();
        let a = Arc::new(ConnActivity::new());
        let after = Instant::now();
        assert_eq!(a.open_streams(), 0);
        // Idle from the accept while nothing has happened.
        let d0 = a.idle_deadline(t).unwrap();
        assert!(d0 >= before + t && d0 <= after + t, "{d0:?}");
        std::thread::sleep(ms(30));
        let s1 = a.stream_opened();
        let s2 = a.stream_opened();
        assert_eq!(a.open_streams(), 2);
        assert_eq!(a.idle_deadline(t), None);
        std::thread::sleep(ms(30));
        drop(s1);
        assert_eq!(a.open_streams(), 1);
        assert_eq!(a.idle_deadline(t), None, "one stream is still open");
        std::thread::sleep(ms(30));
        let closing = Instant::now();
        drop(s2);
        let closed = Instant::now();
        assert_eq!(a.open_streams(), 0);
        // Idle from the last close, not from the accept.
        let d = a.idle_deadline(t).unwrap();
        assert!(d >= closing + t && d <= closed + t, "{d:?} vs {closing:?}");
        assert!(d >= d0 + ms(90), "{d:?} vs {d0:?}");
        // A stream that opens and closes moves it on again.
        std::thread::sleep(ms(20));
        drop(a.stream_opened());
        assert!(a.idle_deadline(t).unwrap() >= d + ms(20));
    }

    #[test]
    fn registration_is_removed_on_drop_unless_replaced() {
        let reg = Connections::new();
        let key: ConnKey = (
            "127.0.0.1:1".parse().unwrap(),
            "127.0.0.1:2".parse().unwrap(),
        );
        let (a, b) = (Arc::new(ConnActivity::new()), Arc::new(ConnActivity::new()));
        let ra = reg.register(key, a.clone());
        assert!(Arc::ptr_eq(&reg.get(&key).unwrap(), &a));
        // A new connection with the same addresses replaces it; the old
        // one's drop leaves the new one in place.
        let rb = reg.register(key, b.clone());
        drop(ra);
        assert!(Arc::ptr_eq(&reg.get(&key).unwrap(), &b));
        assert_eq!(reg.len(), 1);
        drop(rb);
        assert!(reg.is_empty());
    }

    #[test]
    fn requests_find_their_connection_by_tcp_connect_info() {
        let reg = Connections::new();
        assert!(reg.for_request(&http::Request::new(())).is_none());
        // TcpConnectInfo has no public constructor: make one from a socket
        // pair on loopback, then look that pair up.
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let l = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
            let c = TcpStream::connect(l.local_addr().unwrap()).await.unwrap();
            let (s, _) = l.accept().await.unwrap();
            let pair = (s.local_addr().unwrap(), s.peer_addr().unwrap());
            let b = Arc::new(ConnActivity::new());
            let _rb = reg.register(pair, b.clone());
            let mut req = http::Request::new(());
            req.extensions_mut().insert(s.connect_info());
            assert!(Arc::ptr_eq(&reg.for_request(&req).unwrap(), &b));
            drop(c);
        });
    }
}
