//! A Liberty on USB without a tty (LIBERTY.md, "Links"): the unit enumerates as
//! vendor 0x0F44, product 0xFF20 once its USB chip (a Cypress FX2) has its
//! firmware, 0xFF21 before. Commands go to bulk OUT 0x04, replies and records
//! come from bulk IN 0x88 (polhemus_ros_driver `liberty.hpp`); no kernel driver
//! makes a tty of it, so the host does the bulk transfers itself, here through
//! `nusb` (pure Rust, Linux usbfs / macOS IOKit / Windows WinUSB).
//!
//! The framing sits in [`UsbTransport`], over the small [`BulkEndpoints`] trait:
//! [`NusbBulk`] is the real pair of endpoints, and tests drive the same framing
//! through a fake one (`tests/usb_framing.rs`). A bulk IN transfer ends at a short
//! packet, so records arrive split across transfers anywhere, several to a
//! transfer, with zero-length packets between: [`UsbTransport`] hands the decoder
//! a plain byte stream, as a serial port does.

use crate::transport::{Transport, TransportError};
use std::collections::VecDeque;
use std::fmt;
use std::time::{Duration, Instant};

/// Polhemus's USB vendor id.
pub const VENDOR_ID: u16 = 0x0F44;
/// A Liberty v2 with its firmware loaded: ready.
pub const PRODUCT_READY: u16 = 0xFF20;
/// A Liberty v2 before its firmware is loaded (polhemus_ros_driver
/// `polhemus_tf_broadcaster.cpp`: "it has ProductId 0xff21 before").
pub const PRODUCT_NEEDS_FIRMWARE: u16 = 0xFF21;
/// The bulk OUT endpoint commands go to.
pub const ENDPOINT_OUT: u8 = 0x04;
/// The bulk IN endpoint replies and records come from.
pub const ENDPOINT_IN: u8 = 0x88;

/// How long a write may wait for the unit to take its bytes, by default (the ROS
/// driver's `TIMEOUT`, 1000 ms).
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(1);
/// Halts cleared in a row, with no byte between, before a stalled endpoint is an error.
pub const STALL_RETRIES: u32 = 3;
/// Failed transfers (protocol faults) in a row before the link is an error.
const FAULT_RETRIES: u32 = 3;
/// IN transfers [`UsbTransport::clear_input`] discards at most (a streaming unit
/// never runs dry; this bounds the drain).
const DRAIN_LIMIT: usize = 64;

/// Why one bulk transfer failed.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum BulkError {
    /// Nothing completed in time.
    Timeout,
    /// The endpoint is halted (the device answered STALL); clear the halt to go on.
    Stall,
    /// The device is gone (unplugged, powered off).
    Disconnected,
    /// A protocol fault or another failure, in words.
    Fault(String),
}

impl fmt::Display for BulkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BulkError::Timeout => f.write_str("timed out"),
            BulkError::Stall => f.write_str("endpoint stalled"),
            BulkError::Disconnected => f.write_str("device disconnected"),
            BulkError::Fault(what) => f.write_str(what),
        }
    }
}

/// What one bulk OUT transfer did: the bytes the device took, and how it ended
/// (a transfer that failed may still have sent some).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sent {
    /// Bytes the device took.
    pub len: usize,
    /// How the transfer ended.
    pub status: Result<(), BulkError>,
}

/// A unit's pair of bulk endpoints, one transfer at a time: the seam between the
/// framing of [`UsbTransport`] and a USB stack (or a test's fake).
pub trait BulkEndpoints: Send {
    /// Waits at most `timeout` for one bulk IN transfer and appends its bytes to
    /// `into`: none for a zero-length packet, and whatever arrived before an error.
    fn read_in(&mut self, into: &mut Vec<u8>, timeout: Duration) -> Result<(), BulkError>;
    /// One bulk OUT transfer of `bytes` (empty: a zero-length packet), waiting at
    /// most `timeout` for the device to take them.
    fn write_out(&mut self, bytes: &[u8], timeout: Duration) -> Sent;
    /// Clears a halt (stall) of the endpoint at `address` ([`ENDPOINT_IN`] or
    /// [`ENDPOINT_OUT`]), keeping any bytes already received.
    fn clear_halt(&mut self, address: u8) -> Result<(), BulkError>;
    /// The OUT endpoint's packet size: a write of a multiple of it ends with a
    /// zero-length packet.
    fn max_packet_size_out(&self) -> usize;
}

/// A Liberty on USB as a byte stream: bulk IN transfers reassembled in order,
/// writes as bulk OUT transfers, halts cleared, an unplug reported as
/// [`TransportError::Disconnected`] as the serial transport reports it.
pub struct UsbTransport<B> {
    bulk: B,
    name: String,
    /// Bytes received and not yet read (a transfer may carry more than the reader's buffer).
    pending: VecDeque<u8>,
    scratch: Vec<u8>,
    write_timeout: Duration,
    /// Why the link is gone, once it is: every later call fails the same way.
    gone: Option<String>,
}

impl<B> fmt::Debug for UsbTransport<B> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("UsbTransport")
            .field("name", &self.name)
            .field("pending", &self.pending.len())
            .finish_non_exhaustive()
    }
}

impl<B: BulkEndpoints> UsbTransport<B> {
    /// The framing over a pair of bulk endpoints; `name` names it in messages.
    pub fn new(bulk: B, name: impl Into<String>) -> Self {
        Self {
            bulk,
            name: name.into(),
            pending: VecDeque::new(),
            scratch: Vec::new(),
            write_timeout: WRITE_TIMEOUT,
            gone: None,
        }
    }

    /// How long a write may wait for the unit to take its bytes (default [`WRITE_TIMEOUT`]).
    #[must_use]
    pub fn with_write_timeout(mut self, timeout: Duration) -> Self {
        self.write_timeout = timeout;
        self
    }

    /// The endpoints underneath.
    pub fn bulk(&self) -> &B {
        &self.bulk
    }

    fn disconnected(&mut self, detail: String) -> TransportError {
        self.gone = Some(detail.clone());
        TransportError::Disconnected {
            what: self.name.clone(),
            detail,
        }
    }

    fn check_gone(&self) -> Result<(), TransportError> {
        match &self.gone {
            Some(detail) => Err(TransportError::Disconnected {
                what: self.name.clone(),
                detail: detail.clone(),
            }),
            None => Ok(()),
        }
    }

    fn failure(&self, kind: std::io::ErrorKind, message: String) -> TransportError {
        TransportError::Io {
            what: self.name.clone(),
            source: std::io::Error::new(kind, message),
        }
    }

    /// Clears a halt; a device that went away meanwhile is a disconnect.
    fn clear(&mut self, address: u8, stalls: u32) -> Result<(), TransportError> {
        if stalls > STALL_RETRIES {
            return Err(self.failure(
                std::io::ErrorKind::Other,
                format!(
                    "bulk endpoint {address:#04x} stalled {stalls} times in a row and clearing \
                     the halt did not help: unplug the unit's USB cable and plug it in again, \
                     or power-cycle the unit"
                ),
            ));
        }
        match self.bulk.clear_halt(address) {
            Ok(()) => Ok(()),
            Err(BulkError::Disconnected) => {
                Err(self.disconnected(format!("device disconnected (endpoint {address:#04x})")))
            }
            Err(e) => Err(self.failure(
                std::io::ErrorKind::Other,
                format!(
                    "bulk endpoint {address:#04x} stalled and its halt could not be cleared: {e}"
                ),
            )),
        }
    }

    /// Moves what the last transfer brought into `pending`; the bytes read into `buf`.
    fn hand_out(&mut self, buf: &mut [u8]) -> usize {
        let n = buf.len().min(self.pending.len());
        for (dst, src) in buf.iter_mut().zip(self.pending.drain(..n)) {
            *dst = src;
        }
        n
    }
}

impl<B: BulkEndpoints> Transport for UsbTransport<B> {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        // Bytes received before an unplug are read before the unplug is reported.
        if !self.pending.is_empty() || buf.is_empty() {
            return Ok(self.hand_out(buf));
        }
        self.check_gone()?;
        let deadline = Instant::now() + timeout;
        let mut stalls = 0u32;
        let mut faults = 0u32;
        loop {
            self.scratch.clear();
            let left = deadline.saturating_duration_since(Instant::now());
            let status = self.bulk.read_in(&mut self.scratch, left);
            self.pending.extend(self.scratch.iter());
            if !self.scratch.is_empty() {
                stalls = 0;
                faults = 0;
            }
            match status {
                Ok(()) => {}
                Err(BulkError::Timeout) => return Ok(self.hand_out(buf)),
                Err(BulkError::Stall) => {
                    stalls += 1;
                    self.clear(ENDPOINT_IN, stalls)?;
                }
                Err(BulkError::Disconnected) => {
                    let e = self.disconnected("device disconnected (bulk IN 0x88)".to_owned());
                    if self.pending.is_empty() {
                        return Err(e);
                    }
                }
                Err(BulkError::Fault(what)) => {
                    faults += 1;
                    if faults > FAULT_RETRIES {
                        return Err(self.failure(
                            std::io::ErrorKind::Other,
                            format!("bulk IN 0x88 failed {faults} times in a row: {what}"),
                        ));
                    }
                }
            }
            // A zero-length packet ends a transfer and carries nothing: wait on.
            if !self.pending.is_empty() || Instant::now() >= deadline {
                return Ok(self.hand_out(buf));
            }
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.check_gone()?;
        let deadline = Instant::now() + self.write_timeout;
        let mut rest = bytes;
        let mut stalls = 0u32;
        let mut faults = 0u32;
        let packet = self.bulk.max_packet_size_out().max(1);
        // A transfer whose last packet is full has not ended for the device: a
        // zero-length packet ends it (polhemus_ros_driver `device_write`).
        let mut zero_length_due = !bytes.is_empty() && bytes.len().is_multiple_of(packet);
        while !rest.is_empty() || zero_length_due {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(self.failure(
                    std::io::ErrorKind::TimedOut,
                    format!(
                        "bulk OUT 0x04: the unit took no data for {:?}, {} of {} bytes not sent",
                        self.write_timeout,
                        rest.len(),
                        bytes.len()
                    ),
                ));
            }
            let chunk = &rest[..rest.len().min(64 * packet)];
            let sent = self.bulk.write_out(chunk, left);
            let taken = sent.len.min(chunk.len());
            rest = &rest[taken..];
            if chunk.is_empty() && sent.status.is_ok() {
                zero_length_due = false;
            }
            if taken > 0 {
                stalls = 0;
                faults = 0;
            }
            match sent.status {
                // A timeout is reported at the deadline above, with what was not sent.
                Ok(()) | Err(BulkError::Timeout) => {}
                Err(BulkError::Stall) => {
                    stalls += 1;
                    self.clear(ENDPOINT_OUT, stalls)?;
                }
                Err(BulkError::Disconnected) => {
                    return Err(self.disconnected("device disconnected (bulk OUT 0x04)".to_owned()));
                }
                Err(BulkError::Fault(what)) => {
                    faults += 1;
                    if faults > FAULT_RETRIES {
                        return Err(self.failure(
                            std::io::ErrorKind::Other,
                            format!("bulk OUT 0x04 failed {faults} times in a row: {what}"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    fn clear_input(&mut self) -> Result<(), TransportError> {
        self.pending.clear();
        self.check_gone()?;
        // Transfers that completed and were not collected are input received: drop them.
        for _ in 0..DRAIN_LIMIT {
            self.scratch.clear();
            match self.bulk.read_in(&mut self.scratch, Duration::ZERO) {
                Ok(()) => {}
                // Nothing more in: done. A fault: the next read reports it.
                Err(BulkError::Timeout | BulkError::Fault(_)) => break,
                Err(BulkError::Stall) => self.clear(ENDPOINT_IN, 1)?,
                Err(BulkError::Disconnected) => {
                    return Err(self.disconnected("device disconnected (bulk IN 0x88)".to_owned()));
                }
            }
        }
        Ok(())
    }

    fn name(&self) -> String {
        self.name.clone()
    }
}

/// What a Polhemus device on USB is, by its product id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum UnitState {
    /// A Liberty v2 with its firmware (0xFF20): it can be opened.
    Ready,
    /// A Liberty v2 waiting for its firmware (0xFF21).
    NeedsFirmware,
    /// Another Polhemus product (an older Liberty, a Patriot, a Fastrak, …).
    Other,
}

impl UnitState {
    /// The state of a product id of vendor [`VENDOR_ID`].
    pub fn of_product(product_id: u16) -> Self {
        match product_id {
            PRODUCT_READY => UnitState::Ready,
            PRODUCT_NEEDS_FIRMWARE => UnitState::NeedsFirmware,
            _ => UnitState::Other,
        }
    }
}

/// Where a device sits: its bus and its address on the bus (as `lsusb` prints them).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UsbAddress {
    /// The bus (a number on Linux, the host controller's id elsewhere).
    pub bus: String,
    /// The device's address on the bus.
    pub address: u8,
}

impl UsbAddress {
    /// Whether two bus names are the same bus (`001` and `1` are).
    fn same_bus(&self, bus: &str) -> bool {
        match (self.bus.parse::<u32>(), bus.parse::<u32>()) {
            (Ok(a), Ok(b)) => a == b,
            _ => self.bus == bus,
        }
    }

    /// The device node on Linux, for messages (`/dev/bus/usb/001/014`).
    pub fn node(&self) -> String {
        match self.bus.parse::<u32>() {
            Ok(bus) => format!("/dev/bus/usb/{bus:03}/{:03}", self.address),
            Err(_) => format!("bus {} address {}", self.bus, self.address),
        }
    }
}

impl fmt::Display for UsbAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.bus, self.address)
    }
}

/// A Polhemus device seen on USB.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UsbUnit {
    /// Where it is.
    pub at: UsbAddress,
    /// Its product id (vendor [`VENDOR_ID`]).
    pub product_id: u16,
    /// Its product string, when the system knows it.
    pub product: Option<String>,
    /// Its serial number, when the system knows it.
    pub serial: Option<String>,
}

impl UsbUnit {
    /// Ready, waiting for firmware, or another product.
    pub fn state(&self) -> UnitState {
        UnitState::of_product(self.product_id)
    }

    /// The port spec that opens it (`usb:1:14`).
    pub fn spec(&self) -> String {
        format!("usb:{}", self.at)
    }
}

impl fmt::Display for UsbUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.state() {
            UnitState::Ready => "Liberty on USB, ready".to_owned(),
            UnitState::NeedsFirmware => {
                "Liberty on USB, waiting for its firmware (fxload)".to_owned()
            }
            UnitState::Other => "Polhemus device, not a Liberty v2".to_owned(),
        };
        write!(
            f,
            "{} ({what}; {VENDOR_ID:04x}:{:04x}",
            self.spec(),
            self.product_id
        )?;
        if let Some(p) = &self.product {
            write!(f, " {p}")?;
        }
        if let Some(s) = &self.serial {
            write!(f, ", serial {s}")?;
        }
        f.write_str(")")
    }
}

/// How to load the firmware of a unit seen as 0xFF21, in words.
pub fn firmware_advice(at: &UsbAddress) -> String {
    format!(
        "its USB chip (a Cypress FX2) needs Polhemus's firmware after every power-on. Load it \
         with fxload: `sudo fxload -t fx2 -D {} -I LbtyUsbHS.hex -s a3load.hex` (both .hex files \
         come with Polhemus's host software; the polhemus_ros_driver's udev rules, \
         90-Polhemus_trkr.rules, run this on every plug-in from /usr/local/share/PolhemusUsb/). \
         The unit then comes back as {VENDOR_ID:04x}:{PRODUCT_READY:04x} at a new address",
        at.node()
    )
}

/// How to let this user open a unit the system refused, in words.
pub fn permission_advice(at: &UsbAddress) -> String {
    format!(
        "this user may not open {}. Add a udev rule, e.g. /etc/udev/rules.d/90-polhemus-liberty.rules \
         with the line `SUBSYSTEM==\"usb\", ATTR{{idVendor}}==\"0f44\", ATTR{{idProduct}}==\"ff20\", \
         MODE=\"0660\", GROUP=\"plugdev\"` (and be in group plugdev), then \
         `sudo udevadm control --reload-rules` and plug the unit in again",
        at.node()
    )
}

/// Why no USB unit could be chosen or opened.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum UsbError {
    /// The system could not be asked for its USB devices.
    #[error("cannot list the USB devices ({0}), so no Liberty on USB can be found")]
    Listing(String),
    /// No Liberty is on USB.
    #[error("no Liberty on USB (vendor 0f44, product ff20 or ff21){}", found_list(.found))]
    NoUnit {
        /// The Polhemus devices that were seen (none of them a Liberty v2).
        found: Vec<UsbUnit>,
    },
    /// `usb` is ambiguous: several units are plugged in.
    #[error("several Liberty units on USB: say which with usb:BUS:ADDR{}", found_list(.found))]
    SeveralUnits {
        /// The units.
        found: Vec<UsbUnit>,
    },
    /// Nothing of Polhemus's at the address asked.
    #[error("no Polhemus device at USB {at}{}", found_list(.found))]
    NotFound {
        /// The address asked.
        at: UsbAddress,
        /// What is on USB.
        found: Vec<UsbUnit>,
    },
    /// The unit has no firmware yet (0xFF21).
    #[error("the Liberty at USB {at} ({VENDOR_ID:04x}:{PRODUCT_NEEDS_FIRMWARE:04x}) has no firmware loaded: {}", firmware_advice(.at))]
    NeedsFirmware {
        /// Where it is.
        at: UsbAddress,
    },
    /// A Polhemus device that is not a Liberty v2.
    #[error(
        "USB {at} is Polhemus product {product_id:04x}, not a Liberty v2 ({VENDOR_ID:04x}:{PRODUCT_READY:04x})"
    )]
    NotLiberty {
        /// Where it is.
        at: UsbAddress,
        /// Its product id.
        product_id: u16,
    },
    /// The system refused to open the device node.
    #[error("permission denied on the Liberty at USB {at}: {}", permission_advice(.at))]
    PermissionDenied {
        /// Where it is.
        at: UsbAddress,
    },
    /// Another program (or a kernel driver) holds the unit.
    #[error(
        "the Liberty at USB {at} is in use by another program ({detail}); close it and try again"
    )]
    Busy {
        /// Where it is.
        at: UsbAddress,
        /// What the system said.
        detail: String,
    },
    /// The unit's descriptors lack the expected endpoints.
    #[error(
        "the Liberty at USB {at} has no bulk OUT {ENDPOINT_OUT:#04x} and bulk IN {ENDPOINT_IN:#04x} \
         endpoints (its descriptors list: {found}); is its firmware loaded and is it a Liberty v2?"
    )]
    NoEndpoints {
        /// Where it is.
        at: UsbAddress,
        /// The endpoints the descriptors list, in words.
        found: String,
    },
    /// Anything else the system said while opening the unit.
    #[error("cannot open the Liberty at USB {at}: {detail}")]
    Open {
        /// Where it is.
        at: UsbAddress,
        /// What failed.
        detail: String,
    },
}

fn found_list(found: &[UsbUnit]) -> String {
    if found.is_empty() {
        "; no Polhemus device is on USB".to_owned()
    } else {
        let units: Vec<String> = found.iter().map(ToString::to_string).collect();
        format!("; found: {}", units.join("; "))
    }
}

/// Chooses the unit to open: the one at `at`, or the only Liberty v2 when `at`
/// is `None`. A unit waiting for its firmware is an error that says how to load it.
pub fn select<'a>(units: &'a [UsbUnit], at: Option<&UsbAddress>) -> Result<&'a UsbUnit, UsbError> {
    let chosen = if let Some(at) = at {
        units
            .iter()
            .find(|u| u.at.address == at.address && at.same_bus(&u.at.bus))
            .ok_or_else(|| UsbError::NotFound {
                at: at.clone(),
                found: units.to_vec(),
            })?
    } else {
        let liberties: Vec<&UsbUnit> = units
            .iter()
            .filter(|u| u.state() != UnitState::Other)
            .collect();
        match liberties.as_slice() {
            [] => {
                return Err(UsbError::NoUnit {
                    found: units.to_vec(),
                });
            }
            [one] => *one,
            _ => {
                return Err(UsbError::SeveralUnits {
                    found: liberties.into_iter().cloned().collect(),
                });
            }
        }
    };
    match chosen.state() {
        UnitState::Ready => Ok(chosen),
        UnitState::NeedsFirmware => Err(UsbError::NeedsFirmware {
            at: chosen.at.clone(),
        }),
        UnitState::Other => Err(UsbError::NotLiberty {
            at: chosen.at.clone(),
            product_id: chosen.product_id,
        }),
    }
}

/// The Polhemus devices on USB (vendor [`VENDOR_ID`]), in bus and address order.
pub fn list_units() -> Result<Vec<UsbUnit>, UsbError> {
    Ok(polhemus_devices()?
        .into_iter()
        .map(|(unit, _)| unit)
        .collect())
}

fn polhemus_devices() -> Result<Vec<(UsbUnit, nusb::DeviceInfo)>, UsbError> {
    use nusb::MaybeFuture;
    let devices = nusb::list_devices()
        .wait()
        .map_err(|e| UsbError::Listing(e.to_string()))?;
    let mut units: Vec<(UsbUnit, nusb::DeviceInfo)> = devices
        .filter(|d| d.vendor_id() == VENDOR_ID)
        .map(|d| {
            let unit = UsbUnit {
                at: UsbAddress {
                    bus: d.bus_id().to_owned(),
                    address: d.device_address(),
                },
                product_id: d.product_id(),
                product: d.product_string().map(str::to_owned),
                serial: d.serial_number().map(str::to_owned),
            };
            (unit, d)
        })
        .collect();
    units.sort_by(|(a, _), (b, _)| {
        let bus = |u: &UsbUnit| {
            (
                u.at.bus.parse::<u32>().unwrap_or(u32::MAX),
                u.at.bus.clone(),
            )
        };
        (bus(a), a.at.address).cmp(&(bus(b), b.at.address))
    });
    Ok(units)
}

/// Opens a Liberty on USB: the one at `at`, or the only one plugged in.
pub fn open(at: Option<&UsbAddress>) -> Result<UsbTransport<NusbBulk>, UsbError> {
    let devices = polhemus_devices()?;
    let units: Vec<UsbUnit> = devices.iter().map(|(u, _)| u.clone()).collect();
    let chosen = select(&units, at)?;
    let Some((_, info)) = devices.iter().find(|(u, _)| u == chosen) else {
        return Err(UsbError::NotFound {
            at: chosen.at.clone(),
            found: units.clone(),
        });
    };
    let bulk = NusbBulk::open(info, &chosen.at)?;
    Ok(UsbTransport::new(bulk, chosen.spec()))
}

/// IN transfers kept submitted, so the host polls the unit while the last one is read.
const IN_FLIGHT: usize = 4;
/// Bytes asked of one IN transfer (a multiple of both the full- and the high-speed
/// packet size; a transfer ends early at the unit's first short packet).
const IN_TRANSFER_LEN: usize = 4096;
/// How long cancelled transfers may take to come back.
const CANCEL_WAIT: Duration = Duration::from_millis(500);

/// A Liberty's bulk endpoints through `nusb`, its interface claimed.
pub struct NusbBulk {
    ep_in: nusb::Endpoint<nusb::transfer::Bulk, nusb::transfer::In>,
    ep_out: nusb::Endpoint<nusb::transfer::Bulk, nusb::transfer::Out>,
    in_len: usize,
    /// Bytes of transfers collected while clearing a halt, read next.
    stash: Vec<u8>,
    // Held so that the claim lasts as long as the endpoints.
    _interface: nusb::Interface,
}

impl fmt::Debug for NusbBulk {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("NusbBulk")
            .field("in", &self.ep_in.endpoint_address())
            .field("out", &self.ep_out.endpoint_address())
            .finish_non_exhaustive()
    }
}

fn bulk_error(e: nusb::transfer::TransferError) -> BulkError {
    use nusb::transfer::TransferError as T;
    match e {
        T::Cancelled => BulkError::Timeout,
        T::Stall => BulkError::Stall,
        T::Disconnected => BulkError::Disconnected,
        other => BulkError::Fault(other.to_string()),
    }
}

fn open_error(e: &nusb::Error, at: &UsbAddress) -> UsbError {
    match e.kind() {
        nusb::ErrorKind::PermissionDenied => UsbError::PermissionDenied { at: at.clone() },
        nusb::ErrorKind::Busy => UsbError::Busy {
            at: at.clone(),
            detail: e.to_string(),
        },
        _ => UsbError::Open {
            at: at.clone(),
            detail: e.to_string(),
        },
    }
}

impl NusbBulk {
    /// Opens the device, finds the interface with bulk OUT 0x04 and bulk IN 0x88 in
    /// its descriptors, and claims it (detaching a kernel driver bound by hand).
    fn open(info: &nusb::DeviceInfo, at: &UsbAddress) -> Result<Self, UsbError> {
        use nusb::MaybeFuture;
        use nusb::descriptors::TransferType;
        let device = info.open().wait().map_err(|e| open_error(&e, at))?;
        if device.active_configuration().is_err() {
            // Unconfigured (macOS leaves vendor-class devices so): take the first configuration.
            let first = device
                .configurations()
                .next()
                .map(|c| c.configuration_value());
            if let Some(value) = first {
                device
                    .set_configuration(value)
                    .wait()
                    .map_err(|e| open_error(&e, at))?;
            }
        }
        let mut listed = Vec::new();
        let mut chosen = None;
        if let Ok(config) = device.active_configuration() {
            for alt in config.interface_alt_settings() {
                let bulk = |address: u8| {
                    alt.endpoints().any(|ep| {
                        ep.address() == address && ep.transfer_type() == TransferType::Bulk
                    })
                };
                for ep in alt.endpoints() {
                    listed.push(format!(
                        "interface {} alt {}: {:?} {:#04x}",
                        alt.interface_number(),
                        alt.alternate_setting(),
                        ep.transfer_type(),
                        ep.address()
                    ));
                }
                if chosen.is_none() && bulk(ENDPOINT_OUT) && bulk(ENDPOINT_IN) {
                    chosen = Some((alt.interface_number(), alt.alternate_setting()));
                }
            }
        }
        let Some((number, alt)) = chosen else {
            return Err(UsbError::NoEndpoints {
                at: at.clone(),
                found: if listed.is_empty() {
                    "no endpoint".to_owned()
                } else {
                    listed.join(", ")
                },
            });
        };
        let interface = device
            .detach_and_claim_interface(number)
            .wait()
            .map_err(|e| open_error(&e, at))?;
        if alt != 0 {
            interface
                .set_alt_setting(alt)
                .wait()
                .map_err(|e| open_error(&e, at))?;
        }
        let ep_in = interface
            .endpoint::<nusb::transfer::Bulk, nusb::transfer::In>(ENDPOINT_IN)
            .map_err(|e| open_error(&e, at))?;
        let ep_out = interface
            .endpoint::<nusb::transfer::Bulk, nusb::transfer::Out>(ENDPOINT_OUT)
            .map_err(|e| open_error(&e, at))?;
        let packet = ep_in.max_packet_size().max(1);
        let in_len = (IN_TRANSFER_LEN / packet).max(1) * packet;
        Ok(Self {
            ep_in,
            ep_out,
            in_len,
            stash: Vec::new(),
            _interface: interface,
        })
    }
}

impl BulkEndpoints for NusbBulk {
    fn read_in(&mut self, into: &mut Vec<u8>, timeout: Duration) -> Result<(), BulkError> {
        if !self.stash.is_empty() {
            into.append(&mut self.stash);
            return Ok(());
        }
        while self.ep_in.pending() < IN_FLIGHT {
            let buffer = self.ep_in.allocate(self.in_len);
            self.ep_in.submit(buffer);
        }
        // Not cancelled on timeout: a transfer still waiting keeps its place.
        let Some(done) = self.ep_in.wait_next_complete(timeout) else {
            return Err(BulkError::Timeout);
        };
        into.extend_from_slice(&done.buffer);
        match done.status {
            Ok(()) => {
                let mut buffer = done.buffer;
                buffer.clear();
                self.ep_in.submit(buffer);
                Ok(())
            }
            Err(e) => Err(bulk_error(e)),
        }
    }

    fn write_out(&mut self, bytes: &[u8], timeout: Duration) -> Sent {
        let mut buffer = nusb::transfer::Buffer::new(bytes.len());
        buffer.extend_from_slice(bytes);
        self.ep_out.submit(buffer);
        if let Some(done) = self.ep_out.wait_next_complete(timeout) {
            return Sent {
                len: done.actual_len,
                status: done.status.map_err(bulk_error),
            };
        }
        self.ep_out.cancel_all();
        match self.ep_out.wait_next_complete(CANCEL_WAIT) {
            Some(done) => Sent {
                len: done.actual_len,
                status: done.status.map_err(|e| match e {
                    nusb::transfer::TransferError::Cancelled => BulkError::Timeout,
                    other => bulk_error(other),
                }),
            },
            None => Sent {
                len: 0,
                status: Err(BulkError::Fault(
                    "a timed-out OUT transfer was cancelled and did not come back".to_owned(),
                )),
            },
        }
    }

    fn clear_halt(&mut self, address: u8) -> Result<(), BulkError> {
        use nusb::MaybeFuture;
        let cleared = if address == self.ep_in.endpoint_address() {
            // No transfer may be pending while the halt is cleared: collect them,
            // keeping what they brought.
            self.ep_in.cancel_all();
            let deadline = Instant::now() + CANCEL_WAIT;
            while self.ep_in.pending() > 0 {
                let left = deadline.saturating_duration_since(Instant::now());
                let Some(done) = self.ep_in.wait_next_complete(left) else {
                    return Err(BulkError::Fault(
                        "cancelled IN transfers did not come back".to_owned(),
                    ));
                };
                self.stash.extend_from_slice(&done.buffer);
                if done.status == Err(nusb::transfer::TransferError::Disconnected) {
                    return Err(BulkError::Disconnected);
                }
            }
            self.ep_in.clear_halt().wait()
        } else {
            self.ep_out.clear_halt().wait()
        };
        cleared.map_err(|e| match e.kind() {
            nusb::ErrorKind::Disconnected => BulkError::Disconnected,
            _ => BulkError::Fault(e.to_string()),
        })
    }

    fn max_packet_size_out(&self) -> usize {
        self.ep_out.max_packet_size()
    }
}
