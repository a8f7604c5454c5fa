//! Byte streams to and from a Liberty: a serial port (RS-232, or a tty a kernel
//! driver made for a unit on USB: both a device path), a pseudo-terminal, and an
//! in-memory pipe. A current unit on USB has no tty: [`crate::usb`] talks to it.
//! [`crate::port::open`] chooses among them from the port a user names.

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

/// Why a transport failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TransportError {
    /// The other end went away (cable pulled, device closed, pipe dropped).
    #[error("{what}: disconnected ({detail})")]
    Disconnected {
        /// The transport.
        what: String,
        /// What the OS said.
        detail: String,
    },
    /// The device could not be opened.
    #[error("cannot open {path}: {source}")]
    Open {
        /// The device path.
        path: String,
        /// The cause.
        #[source]
        source: serialport::Error,
    },
    /// Any other I/O error.
    #[error("{what}: {source}")]
    Io {
        /// The transport.
        what: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

/// Anything that carries bytes to and from a Liberty.
pub trait Transport: Send {
    /// Reads what has arrived, waiting at most `timeout` for the first byte.
    /// `Ok(0)`: nothing arrived in time. A closed link is an error, never `Ok(0)`.
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError>;
    /// Writes all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError>;
    /// Discards bytes received and not yet read.
    fn clear_input(&mut self) -> Result<(), TransportError>;
    /// A name for messages (the device path).
    fn name(&self) -> String;
}

impl Transport for Box<dyn Transport> {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        (**self).read(buf, timeout)
    }
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        (**self).write_all(bytes)
    }
    fn clear_input(&mut self) -> Result<(), TransportError> {
        (**self).clear_input()
    }
    fn name(&self) -> String {
        (**self).name()
    }
}

fn is_disconnect(kind: std::io::ErrorKind) -> bool {
    use std::io::ErrorKind as K;
    matches!(
        kind,
        K::BrokenPipe
            | K::ConnectionReset
            | K::ConnectionAborted
            | K::NotConnected
            | K::UnexpectedEof
    )
}

/// A serial port: RS-232, a USB serial device, or either end of a pseudo-terminal.
pub struct SerialTransport {
    port: serialport::TTYPort,
    name: String,
    timeout: Duration,
    write_stall: Duration,
}

impl std::fmt::Debug for SerialTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialTransport")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl SerialTransport {
    /// Opens a device path at a baud rate, 8 data bits, no parity, 1 stop bit,
    /// no flow control (LIBERTY.md, "Link").
    pub fn open(path: &str, baud: u32) -> Result<Self, TransportError> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(20))
            .open_native()
            .map_err(|source| TransportError::Open {
                path: path.to_owned(),
                source,
            })?;
        Ok(Self::from_port(port, path.to_owned()))
    }

    /// Wraps an open port (e.g. one end of [`serialport::TTYPort::pair`]).
    pub fn from_port(port: serialport::TTYPort, name: String) -> Self {
        Self {
            port,
            name,
            timeout: Duration::from_millis(100),
            write_stall: WRITE_STALL_LIMIT,
        }
    }

    /// How long a write may wait for a full link before it fails with a timeout
    /// (default [`WRITE_STALL_LIMIT`]). A simulated unit serving a pseudo-terminal
    /// nobody reads wants this short: a real unit's output to nobody is just lost.
    #[must_use]
    pub fn with_write_stall(mut self, stall: Duration) -> Self {
        self.write_stall = stall;
        self
    }

    /// A pseudo-terminal pair: `(controller, device_path_end)`. The simulated
    /// Liberty serves the controller; a driver opens the other end (its path is
    /// [`SerialTransport::name`] of the second) or uses it directly.
    pub fn pty_pair() -> Result<(Self, Self), TransportError> {
        let (master, slave) =
            serialport::TTYPort::pair().map_err(|source| TransportError::Open {
                path: "pseudo-terminal".to_owned(),
                source,
            })?;
        let path = serialport::SerialPort::name(&slave).unwrap_or_else(|| "pty".to_owned());
        Ok((
            Self::from_port(master, format!("{path} (controller)")),
            Self::from_port(slave, path),
        ))
    }

    fn io(&self, source: std::io::Error) -> TransportError {
        if is_disconnect(source.kind()) || source.raw_os_error() == Some(5) {
            TransportError::Disconnected {
                what: self.name.clone(),
                detail: source.to_string(),
            }
        } else {
            TransportError::Io {
                what: self.name.clone(),
                source,
            }
        }
    }

    fn set_timeout(&mut self, timeout: Duration) -> Result<(), TransportError> {
        if timeout != self.timeout {
            serialport::SerialPort::set_timeout(&mut self.port, timeout)
                .map_err(|e| self.io(e.into()))?;
            self.timeout = timeout;
        }
        Ok(())
    }
}

/// The serial ports this machine offers, by path, for a user to choose the Liberty from
/// (USB-serial adapters first). Empty when the system cannot be asked: a port can
/// still be opened by its path.
pub fn available_ports() -> Vec<String> {
    let mut ports: Vec<(bool, String)> = serialport::available_ports()
        .unwrap_or_default()
        .into_iter()
        .map(|p| {
            let usb = matches!(p.port_type, serialport::SerialPortType::UsbPort(_));
            (!usb, p.port_name)
        })
        .collect();
    ports.sort();
    ports.into_iter().map(|(_, name)| name).collect()
}

impl Transport for SerialTransport {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        self.set_timeout(timeout.max(Duration::from_millis(1)))?;
        match self.port.read(buf) {
            // After poll said readable, 0 bytes is end of file: the other end hung up.
            Ok(0) if !buf.is_empty() => Err(TransportError::Disconnected {
                what: self.name.clone(),
                detail: "end of file".to_owned(),
            }),
            Ok(n) => Ok(n),
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => Ok(0),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(0),
            Err(e) => Err(self.io(e)),
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.set_timeout(
            Duration::from_millis(20).min(self.write_stall.max(Duration::from_millis(1))),
        )?;
        let started = Instant::now();
        let mut rest = bytes;
        while !rest.is_empty() {
            if started.elapsed() > self.write_stall {
                return Err(TransportError::Io {
                    what: self.name.clone(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::TimedOut,
                        format!(
                            "link full for {WRITE_STALL_LIMIT:?}, {} bytes not written",
                            rest.len()
                        ),
                    ),
                });
            }
            match self.port.write(rest) {
                Ok(0) => {
                    return Err(TransportError::Disconnected {
                        what: self.name.clone(),
                        detail: "write returned 0".to_owned(),
                    });
                }
                Ok(n) => rest = &rest[n..],
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(self.io(e)),
            }
        }
        Ok(())
    }

    fn clear_input(&mut self) -> Result<(), TransportError> {
        serialport::SerialPort::clear(&self.port, serialport::ClearBuffer::Input)
            .map_err(|e| self.io(e.into()))
    }

    fn name(&self) -> String {
        self.name.clone()
    }
}

/// By default a serial write gives up after the link has stayed full this long, so
/// a reader that went away is reported instead of hanging the writer.
pub const WRITE_STALL_LIMIT: Duration = Duration::from_secs(1);

#[derive(Debug, Default)]
struct Queue {
    bytes: VecDeque<u8>,
    closed: bool,
}

#[derive(Debug, Default)]
struct Channel {
    queue: Mutex<Queue>,
    ready: Condvar,
}

impl Channel {
    fn lock(&self) -> MutexGuard<'_, Queue> {
        self.queue.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// One end of an in-memory byte pipe (for unit tests): what one end writes the
/// other reads; dropping an end disconnects the other.
#[derive(Debug)]
pub struct PipeEnd {
    rx: Arc<Channel>,
    tx: Arc<Channel>,
    name: String,
}

/// Two connected pipe ends.
pub fn pipe_pair() -> (PipeEnd, PipeEnd) {
    let a = Arc::new(Channel::default());
    let b = Arc::new(Channel::default());
    (
        PipeEnd {
            rx: a.clone(),
            tx: b.clone(),
            name: "pipe:a".to_owned(),
        },
        PipeEnd {
            rx: b,
            tx: a,
            name: "pipe:b".to_owned(),
        },
    )
}

impl Drop for PipeEnd {
    fn drop(&mut self) {
        for ch in [&self.rx, &self.tx] {
            ch.lock().closed = true;
            ch.ready.notify_all();
        }
    }
}

impl Transport for PipeEnd {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        let deadline = Instant::now() + timeout;
        let mut q = self.rx.lock();
        loop {
            if !q.bytes.is_empty() {
                let n = buf.len().min(q.bytes.len());
                for (dst, src) in buf.iter_mut().zip(q.bytes.drain(..n)) {
                    *dst = src;
                }
                return Ok(n);
            }
            if q.closed {
                return Err(TransportError::Disconnected {
                    what: self.name.clone(),
                    detail: "other end dropped".to_owned(),
                });
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(0);
            }
            q = self
                .rx
                .ready
                .wait_timeout(q, deadline - now)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        let mut q = self.tx.lock();
        if q.closed {
            return Err(TransportError::Disconnected {
                what: self.name.clone(),
                detail: "other end dropped".to_owned(),
            });
        }
        q.bytes.extend(bytes);
        self.tx.ready.notify_all();
        Ok(())
    }

    fn clear_input(&mut self) -> Result<(), TransportError> {
        self.rx.lock().bytes.clear();
        Ok(())
    }

    fn name(&self) -> String {
        self.name.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pipe_carries_bytes_and_reports_a_dropped_end() {
        let (mut a, mut b) = pipe_pair();
        a.write_all(b"hello").unwrap();
        let mut buf = [0u8; 16];
        assert_eq!(b.read(&mut buf, Duration::from_millis(10)).unwrap(), 5);
        assert_eq!(&buf[..5], b"hello");
        assert_eq!(b.read(&mut buf, Duration::from_millis(5)).unwrap(), 0);
        drop(a);
        assert!(matches!(
            b.read(&mut buf, Duration::from_millis(5)),
            Err(TransportError::Disconnected { .. })
        ));
    }

    #[test]
    fn pty_pair_carries_bytes_and_reports_a_closed_controller() {
        let (mut ctl, mut dev) = SerialTransport::pty_pair().unwrap();
        assert!(dev.name().starts_with("/dev/"));
        ctl.write_all(b"LY\x01").unwrap();
        let mut buf = [0u8; 8];
        let mut got = Vec::new();
        while got.len() < 3 {
            let n = dev.read(&mut buf, Duration::from_millis(200)).unwrap();
            assert!(n > 0);
            got.extend_from_slice(&buf[..n]);
        }
        assert_eq!(got, b"LY\x01");
        dev.write_all(b"P").unwrap();
        let n = ctl.read(&mut buf, Duration::from_millis(200)).unwrap();
        assert_eq!(&buf[..n], b"P");
        drop(ctl);
        let t0 = Instant::now();
        let r = dev.read(&mut buf, Duration::from_millis(50));
        assert!(
            matches!(r, Err(TransportError::Disconnected { .. })),
            "{r:?}"
        );
        assert!(t0.elapsed() < Duration::from_millis(100));
    }
}
