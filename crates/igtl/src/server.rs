//! A TCP server that sends every client each device frame's messages, and never keeps
//! its caller waiting.
//!
//! [`Server::publish`] is called once per device frame from the thread that owns the
//! capture. It encodes nothing and writes nothing: it hands one shared copy of the
//! frame's bytes to each client's bounded queue and returns. Each client has a writer
//! thread (its socket's writes time out) and a reader thread (whatever the client sends
//! is read and discarded, and its end of the connection noticed). A client whose queue
//! is full (it fell [`ServerConfig::queue_frames`] frames behind) or whose socket stays
//! full for [`ServerConfig::write_timeout`] is dropped; one that closes is forgotten.
//! The kernel's send buffer per client is kept small
//! ([`ServerConfig::send_buffer_bytes`]), so that a client that stopped reading is
//! found out within seconds instead of having megabytes of stale poses queued for it.
//! Either way the capture goes on, untouched.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::message::{Timestamp, encode_transform};
use phalanx_core::math::{Rotation3, Vector3};

/// How the server treats its clients.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServerConfig {
    /// Device frames a client may fall behind before it is dropped (the capture never
    /// waits for it).
    pub queue_frames: usize,
    /// How long one write to a client may block before it is dropped.
    pub write_timeout: Duration,
    /// The kernel's send buffer per client, bytes (`SO_SNDBUF`; Linux doubles it).
    /// Left to the kernel, loopback buffers grow to megabytes: a client that stopped
    /// reading would get tens of seconds of stale poses queued before its writes
    /// blocked. `None` leaves it to the kernel.
    pub send_buffer_bytes: Option<usize>,
}

impl Default for ServerConfig {
    /// Half a second of a 240 Hz tracker queued per client; a write blocked for half a
    /// second drops the client; 128 kB of kernel buffer (about a second of a
    /// two-receiver stream, a quarter of a second of sixteen receivers).
    fn default() -> Self {
        Self {
            queue_frames: 120,
            write_timeout: Duration::from_millis(500),
            send_buffer_bytes: Some(128 * 1024),
        }
    }
}

/// One device frame's messages, encoded once for every client.
#[derive(Debug, Clone)]
pub struct FrameMessages {
    bytes: Vec<u8>,
    messages: usize,
    born: Instant,
}

impl FrameMessages {
    /// An empty frame; `born` is when the device frame arrived (the start of the
    /// latency measured to each client's socket).
    pub fn new(born: Instant) -> Self {
        Self {
            bytes: Vec::with_capacity(16 * crate::message::TRANSFORM_MESSAGE_SIZE),
            messages: 0,
            born,
        }
    }

    /// Adds a `TRANSFORM` message.
    pub fn push_transform(
        &mut self,
        device_name: &str,
        timestamp: Timestamp,
        rotation: &Rotation3,
        translation_mm: &Vector3,
    ) {
        encode_transform(
            &mut self.bytes,
            device_name,
            timestamp,
            rotation,
            translation_mm,
        );
        self.messages += 1;
    }

    /// Messages in the frame.
    pub fn len(&self) -> usize {
        self.messages
    }

    /// Whether the frame holds no message.
    pub fn is_empty(&self) -> bool {
        self.messages == 0
    }

    /// The encoded messages, back to back.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
}

/// What the server has done so far.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServerStats {
    /// Clients connected now.
    pub clients: usize,
    /// Clients accepted since the start.
    pub accepted: u64,
    /// Clients dropped for falling behind (queue full or a write timed out).
    pub dropped_slow: u64,
    /// Clients that closed their connection.
    pub left: u64,
    /// Device frames published.
    pub frames: u64,
    /// Messages written to sockets, all clients.
    pub messages_sent: u64,
    /// Bytes written to sockets, all clients.
    pub bytes_sent: u64,
    /// Device frame to socket (the frame's bytes handed to the kernel), over the last
    /// [`LATENCY_SAMPLES`] writes: median, 99th percentile, largest.
    pub latency: Option<Latency>,
}

/// Latency percentiles, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Latency {
    /// Writes measured.
    pub samples: usize,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

/// Latency samples kept (the most recent).
pub const LATENCY_SAMPLES: usize = 1 << 20;

const ALIVE: u8 = 0;
const LEFT: u8 = 1;
const DROPPED: u8 = 2;

#[derive(Debug, Default)]
struct Shared {
    stop: AtomicBool,
    accepted: AtomicU64,
    dropped_slow: AtomicU64,
    left: AtomicU64,
    frames: AtomicU64,
    messages_sent: AtomicU64,
    bytes_sent: AtomicU64,
    /// Ring of latencies, microseconds.
    latency: Mutex<(Vec<u32>, usize)>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Shared {
    fn record_latency(&self, d: Duration) {
        let us = u32::try_from(d.as_micros()).unwrap_or(u32::MAX);
        let mut g = lock(&self.latency);
        let (ring, next) = &mut *g;
        if ring.len() < LATENCY_SAMPLES {
            ring.push(us);
        } else {
            ring[*next] = us;
            *next = (*next + 1) % LATENCY_SAMPLES;
        }
    }

    fn latency(&self) -> Option<Latency> {
        let mut v = lock(&self.latency).0.clone();
        if v.is_empty() {
            return None;
        }
        v.sort_unstable();
        let at = |p: f64| {
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let i = ((v.len() - 1) as f64 * p).round() as usize;
            f64::from(v[i.min(v.len() - 1)])
        };
        Some(Latency {
            samples: v.len(),
            p50_us: at(0.5),
            p99_us: at(0.99),
            max_us: at(1.0),
        })
    }
}

/// One connected client, as the publishing side holds it.
struct Client {
    queue: SyncSender<Arc<FrameMessages>>,
    stream: TcpStream,
    state: Arc<AtomicU8>,
    threads: [Option<JoinHandle<()>>; 2],
}

impl Client {
    /// Ends the client (once): `how` is `LEFT` or `DROPPED`, counted in `shared`.
    fn end(state: &AtomicU8, stream: &TcpStream, shared: &Shared, how: u8) {
        if state
            .compare_exchange(ALIVE, how, Ordering::AcqRel, Ordering::Acquire)
            .is_ok()
        {
            let counter = if how == DROPPED {
                &shared.dropped_slow
            } else {
                &shared.left
            };
            counter.fetch_add(1, Ordering::Relaxed);
        }
        let _ = stream.shutdown(Shutdown::Both);
    }
}

/// The OpenIGTLink server: accepts clients on its own thread, sends each published
/// frame to all of them.
///
/// ```no_run
/// use phalanx_igtl::message::Timestamp;
/// use phalanx_igtl::server::{FrameMessages, Server, ServerConfig};
/// use phalanx_core::math::{Rotation3, Vector3};
/// let server = Server::bind("127.0.0.1:18944", ServerConfig::default()).unwrap();
/// let mut frame = FrameMessages::new(std::time::Instant::now());
/// frame.push_transform("station_1", Timestamp::from_secs(0.0), &Rotation3::identity(), &Vector3::zeros());
/// server.publish(frame); // returns at once, whatever the clients do
/// println!("{:?}", server.stats());
/// ```
pub struct Server {
    local_addr: SocketAddr,
    config: ServerConfig,
    clients: Mutex<Vec<Client>>,
    incoming: Mutex<Receiver<Client>>,
    shared: Arc<Shared>,
    acceptor: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Server {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Server")
            .field("local_addr", &self.local_addr)
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

/// How often the accepting thread looks for a stop request between connections.
const ACCEPT_POLL: Duration = Duration::from_millis(10);

impl Server {
    /// Listens on `addr` (port 0: any free port, see [`Server::local_addr`]) and starts
    /// the accepting thread `igtl-accept`.
    pub fn bind(addr: impl ToSocketAddrs, config: ServerConfig) -> std::io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let local_addr = listener.local_addr()?;
        let shared = Arc::new(Shared::default());
        let (tx, rx) = mpsc::channel();
        let acceptor = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("igtl-accept".into())
                .spawn(move || accept_loop(&listener, &tx, &shared, config))?
        };
        Ok(Self {
            local_addr,
            config,
            clients: Mutex::new(Vec::new()),
            incoming: Mutex::new(rx),
            shared,
            acceptor: Some(acceptor),
        })
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// Hands a frame's messages to every client and returns at once: a client whose
    /// queue is full is dropped, never waited for.
    pub fn publish(&self, frame: FrameMessages) {
        let frame = Arc::new(frame);
        let mut clients = lock(&self.clients);
        clients.extend(lock(&self.incoming).try_iter());
        let shared = &self.shared;
        let mut ended = Vec::new();
        clients.retain_mut(|c| {
            if c.state.load(Ordering::Acquire) != ALIVE {
                ended.push(std::mem::take(&mut c.threads));
                return false;
            }
            match c.queue.try_send(frame.clone()) {
                Ok(()) => true,
                Err(TrySendError::Full(_)) => {
                    Client::end(&c.state, &c.stream, shared, DROPPED);
                    ended.push(std::mem::take(&mut c.threads));
                    false
                }
                Err(TrySendError::Disconnected(_)) => {
                    Client::end(&c.state, &c.stream, shared, LEFT);
                    ended.push(std::mem::take(&mut c.threads));
                    false
                }
            }
        });
        drop(clients);
        shared.frames.fetch_add(1, Ordering::Relaxed);
        // The ended clients' threads are finishing on their own; they are not joined
        // here, so that publishing never waits.
        drop(ended);
    }

    /// The figures so far.
    pub fn stats(&self) -> ServerStats {
        let clients = {
            let mut c = lock(&self.clients);
            c.extend(lock(&self.incoming).try_iter());
            c.iter()
                .filter(|c| c.state.load(Ordering::Acquire) == ALIVE)
                .count()
        };
        let s = &self.shared;
        ServerStats {
            clients,
            accepted: s.accepted.load(Ordering::Relaxed),
            dropped_slow: s.dropped_slow.load(Ordering::Relaxed),
            left: s.left.load(Ordering::Relaxed),
            frames: s.frames.load(Ordering::Relaxed),
            messages_sent: s.messages_sent.load(Ordering::Relaxed),
            bytes_sent: s.bytes_sent.load(Ordering::Relaxed),
            latency: s.latency(),
        }
    }

    /// Stops accepting, closes every client and joins the threads.
    pub fn shutdown(mut self) -> ServerStats {
        self.stop();
        self.stats()
    }

    fn stop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(a) = self.acceptor.take() {
            let _ = a.join();
        }
        let mut clients = lock(&self.clients);
        clients.extend(lock(&self.incoming).try_iter());
        for c in clients.drain(..) {
            let Client {
                queue,
                state,
                stream,
                mut threads,
            } = c;
            state.store(LEFT, Ordering::Release);
            let _ = stream.shutdown(Shutdown::Both);
            // Closing the queue ends the writer; the shut socket ends the reader.
            drop(queue);
            for t in &mut threads {
                if let Some(t) = t.take() {
                    let _ = t.join();
                }
            }
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}

fn accept_loop(
    listener: &TcpListener,
    clients: &mpsc::Sender<Client>,
    shared: &Arc<Shared>,
    config: ServerConfig,
) {
    while !shared.stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _peer)) => {
                if let Ok(client) = start_client(stream, shared, config) {
                    shared.accepted.fetch_add(1, Ordering::Relaxed);
                    if clients.send(client).is_err() {
                        return;
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(ACCEPT_POLL);
            }
            Err(_) => std::thread::sleep(ACCEPT_POLL),
        }
    }
}

fn start_client(
    stream: TcpStream,
    shared: &Arc<Shared>,
    config: ServerConfig,
) -> std::io::Result<Client> {
    stream.set_nonblocking(false)?;
    stream.set_nodelay(true)?;
    stream.set_write_timeout(Some(config.write_timeout))?;
    if let Some(bytes) = config.send_buffer_bytes {
        socket2::SockRef::from(&stream).set_send_buffer_size(bytes)?;
    }
    let (tx, rx) = mpsc::sync_channel::<Arc<FrameMessages>>(config.queue_frames.max(1));
    let state = Arc::new(AtomicU8::new(ALIVE));
    let writer = {
        let (mut stream, state, shared) = (stream.try_clone()?, state.clone(), shared.clone());
        std::thread::Builder::new()
            .name("igtl-write".into())
            .spawn(move || {
                for frame in rx {
                    if state.load(Ordering::Acquire) != ALIVE {
                        break;
                    }
                    match stream.write_all(frame.bytes()) {
                        Ok(()) => {
                            shared
                                .messages_sent
                                .fetch_add(frame.len() as u64, Ordering::Relaxed);
                            shared
                                .bytes_sent
                                .fetch_add(frame.bytes().len() as u64, Ordering::Relaxed);
                            shared.record_latency(frame.born.elapsed());
                        }
                        Err(e) => {
                            let how = if matches!(
                                e.kind(),
                                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                            ) {
                                DROPPED
                            } else {
                                LEFT
                            };
                            Client::end(&state, &stream, &shared, how);
                            break;
                        }
                    }
                }
                let _ = stream.shutdown(Shutdown::Both);
            })?
    };
    let reader = {
        let (mut stream, state, shared) = (stream.try_clone()?, state.clone(), shared.clone());
        std::thread::Builder::new()
            .name("igtl-read".into())
            .spawn(move || {
                // Whatever a client sends (GET_, STT_ requests) is read and dropped: this
                // server streams everything, unasked.
                let mut buf = [0u8; 4096];
                loop {
                    match stream.read(&mut buf) {
                        Ok(0) | Err(_) => break,
                        Ok(_) => {}
                    }
                }
                Client::end(&state, &stream, &shared, LEFT);
            })?
    };
    Ok(Client {
        queue: tx,
        stream,
        state,
        threads: [Some(writer), Some(reader)],
    })
}
