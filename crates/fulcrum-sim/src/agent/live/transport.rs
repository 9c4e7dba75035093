//! The live hand's transport: a datagram link behind a small trait ([`Link`]), so the hand's
//! rules run the same over a UDP socket ([`UdpLink`], the world's) and over an in-process link in
//! tests.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// A datagram link: what the live hand reads its commands from and answers its states on.
pub trait Link: Send + std::fmt::Debug {
    /// The next datagram waiting, into `buf`: its length, its sender and when it arrived
    /// (`None`: nothing is waiting; never blocks).
    fn receive(&self, buf: &mut [u8]) -> std::io::Result<Option<(usize, SocketAddr, Instant)>>;
    /// Sends `bytes` to `to`.
    fn send_to(&self, bytes: &[u8], to: SocketAddr) -> std::io::Result<usize>;
    /// The address listened on (after binding port 0, the port the system chose).
    fn local_addr(&self) -> std::io::Result<SocketAddr>;
}

/// A non-blocking UDP socket, each datagram stamped by the kernel on arrival.
#[derive(Debug)]
pub struct UdpLink {
    socket: UdpSocket,
}

impl UdpLink {
    /// Binds `address` (non-blocking; the kernel's arrival stamps asked for).
    pub fn bind(address: SocketAddr) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(address)?;
        socket.set_nonblocking(true)?;
        // The kernel stamps each datagram's arrival (where it cannot, the read time stands in).
        #[cfg(unix)]
        let _ = nix::sys::socket::setsockopt(
            &socket,
            nix::sys::socket::sockopt::ReceiveTimestamp,
            &true,
        );
        Ok(Self { socket })
    }
}

impl Link for UdpLink {
    fn receive(&self, buf: &mut [u8]) -> std::io::Result<Option<(usize, SocketAddr, Instant)>> {
        match receive(&self.socket, buf) {
            Ok(d) => Ok(Some(d)),
            Err(e) if e.kind() == ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(e),
        }
    }

    fn send_to(&self, bytes: &[u8], to: SocketAddr) -> std::io::Result<usize> {
        self.socket.send_to(bytes, to)
    }

    fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }
}

/// One datagram from `socket` into `buf`: its length, its sender, and when it arrived — the
/// kernel's stamp (`SO_TIMESTAMP`) brought onto the monotonic clock, so a command's age counts
/// the time it waited in the socket; the read time where there is no stamp.
fn receive(socket: &UdpSocket, buf: &mut [u8]) -> std::io::Result<(usize, SocketAddr, Instant)> {
    #[cfg(unix)]
    {
        use nix::sys::socket::{
            ControlMessageOwned, MsgFlags, SockaddrLike as _, SockaddrStorage, recvmsg,
        };
        use std::os::fd::AsRawFd as _;
        // Room for one `timeval` control message, on the stack (no allocation in the loop).
        let mut space = [0u8; 64];
        let mut iov = [std::io::IoSliceMut::new(buf)];
        let r = recvmsg::<SockaddrStorage>(
            socket.as_raw_fd(),
            &mut iov,
            Some(&mut space),
            MsgFlags::empty(),
        )
        .map_err(std::io::Error::from)?;
        let from = r.address.as_ref().and_then(|a| {
            a.as_sockaddr_in()
                .map(|v4| SocketAddr::from(*v4))
                .or_else(|| a.as_sockaddr_in6().map(|v6| SocketAddr::from(*v6)))
        });
        let Some(from) = from else {
            return Err(std::io::Error::other(format!(
                "a datagram from an address of family {:?}",
                r.address.and_then(|a| a.family())
            )));
        };
        let now = Instant::now();
        let stamped = r.cmsgs().ok().and_then(|mut c| {
            c.find_map(|m| match m {
                ControlMessageOwned::ScmTimestamp(tv) => Some(tv),
                _ => None,
            })
        });
        let arrived = stamped.map_or(now, |tv| {
            let at = std::time::UNIX_EPOCH
                + Duration::new(
                    tv.tv_sec().max(0) as u64,
                    (tv.tv_usec().clamp(0, 999_999) * 1000) as u32,
                );
            // Waited since: never negative, never before the epoch of the monotonic clock (a
            // wall clock stepped back or forward by NTP bounds the error to the step).
            let waited = std::time::SystemTime::now()
                .duration_since(at)
                .unwrap_or(Duration::ZERO);
            now.checked_sub(waited).unwrap_or(now)
        });
        Ok((r.bytes, from, arrived))
    }
    #[cfg(not(unix))]
    {
        let (n, from) = socket.recv_from(buf)?;
        Ok((n, from, Instant::now()))
    }
}
