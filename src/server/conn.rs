//! Accepted connections: [`PrefaceGuard`] closes a connection that does not
//! send its first [`PREFACE_BYTES`] bytes within a timeout (hyper and
//! tonic have no such timeout: a client that connects and sends nothing
//! would otherwise hold a socket and a task forever).
//!
//! Principal type: [`PrefaceGuard`].

use std::io;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;
use tokio::time::Sleep;
use tonic::transport::server::{Connected, TcpConnectInfo};

/// Length of the HTTP/2 client connection preface
/// (`PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n`); a TLS ClientHello is longer.
pub const PREFACE_BYTES: usize = 24;

/// A TCP stream that fails its reads with `TimedOut` when fewer than
/// [`PREFACE_BYTES`] bytes arrived within the timeout from the accept;
/// after that it is the plain stream. Its connection info is tonic's
/// [`TcpConnectInfo`], so `Request::remote_addr` works as usual.
#[derive(Debug)]
pub struct PrefaceGuard {
    inner: TcpStream,
    received: usize,
    deadline: Option<Pin<Box<Sleep>>>,
}

impl PrefaceGuard {
    /// Guards `inner` with `timeout` from now.
    pub fn new(inner: TcpStream, timeout: Duration) -> Self {
        Self {
            inner,
            received: 0,
            deadline: Some(Box::pin(tokio::time::sleep(timeout))),
        }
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
                return Poll::Ready(Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "no HTTP/2 preface within the timeout",
                )));
            }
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
