//! Where a Liberty is, as a user names it, and the one way every caller opens it
//! (FORMATS.md, "Device discovery"): `usb` (the only Liberty on USB), `usb:BUS:ADDR`
//! (the one there, as `lsusb` prints it), or a device path (an RS-232 port, a
//! tty a kernel driver made for a unit, a pseudo-terminal).

use crate::driver::Link;
use crate::transport::{SerialTransport, Transport, TransportError};
use crate::usb::{self, UsbAddress, UsbError};
use std::fmt;

/// The baud rates a Liberty's RS-232 port runs at (manual p. 51, table 2-34).
pub const RS232_BAUDS: [u32; 3] = [38_400, 57_600, 115_200];
/// The RS-232 baud rate a Liberty powers up at (manual p. 51 and p. 81).
pub const DEFAULT_RS232_BAUD: u32 = 115_200;

/// A port as named by the user.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PortSpec {
    /// A Liberty on USB, talked to without a tty: the only one plugged in (`None`)
    /// or the one at an address.
    Usb(Option<UsbAddress>),
    /// A device path: a serial port or a pseudo-terminal.
    Path(String),
}

impl PortSpec {
    /// Reads a port spec: `usb`, `usb:BUS:ADDR` (decimal, as `lsusb` prints them:
    /// `usb:1:14` or `usb:001:014`), or anything else as a device path.
    ///
    /// ```
    /// use phalanx_liberty::port::PortSpec;
    /// assert_eq!(PortSpec::parse("usb").unwrap(), PortSpec::Usb(None));
    /// assert!(matches!(PortSpec::parse("usb:001:014").unwrap(), PortSpec::Usb(Some(a)) if a.address == 14));
    /// assert_eq!(PortSpec::parse("/dev/ttyS0").unwrap(), PortSpec::Path("/dev/ttyS0".into()));
    /// assert!(PortSpec::parse("usb:1").is_err());
    /// ```
    pub fn parse(spec: &str) -> Result<Self, PortError> {
        let bad = || PortError::Spec {
            spec: spec.to_owned(),
        };
        if spec.eq_ignore_ascii_case("usb") {
            return Ok(PortSpec::Usb(None));
        }
        let Some(rest) = spec
            .get(..4)
            .filter(|p| p.eq_ignore_ascii_case("usb:"))
            .and_then(|_| spec.get(4..))
        else {
            if spec.is_empty() {
                return Err(bad());
            }
            return Ok(PortSpec::Path(spec.to_owned()));
        };
        let Some((bus, address)) = rest.split_once(':') else {
            return Err(bad());
        };
        let bus_ok = !bus.is_empty() && bus.bytes().all(|b| b.is_ascii_alphanumeric());
        let address = address.parse::<u8>().map_err(|_| bad())?;
        if !bus_ok || address == 0 {
            return Err(bad());
        }
        Ok(PortSpec::Usb(Some(UsbAddress {
            bus: bus.to_owned(),
            address,
        })))
    }
}

impl fmt::Display for PortSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PortSpec::Usb(None) => f.write_str("usb"),
            PortSpec::Usb(Some(at)) => write!(f, "usb:{at}"),
            PortSpec::Path(path) => f.write_str(path),
        }
    }
}

/// Why a port could not be opened.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PortError {
    /// The spec is malformed.
    #[error(
        "port {spec:?}: expected `usb`, `usb:BUS:ADDR` (decimal, as lsusb prints them, e.g. usb:1:14) or a device path"
    )]
    Spec {
        /// The spec.
        spec: String,
    },
    /// An RS-232 baud rate the Liberty does not run at.
    #[error(
        "RS-232 at {baud} baud: a Liberty's RS-232 port runs at 38400, 57600 or 115200 baud \
         (8 data bits, no parity, 1 stop bit, no handshake; manual p. 51), 115200 from power-on"
    )]
    Baud {
        /// The baud asked.
        baud: u32,
    },
    /// `usb` with `--link rs232`.
    #[error(
        "port {spec}: a Liberty on USB is not an RS-232 link; leave the link at usb, or name the RS-232 port's path"
    )]
    UsbIsNotRs232 {
        /// The spec.
        spec: String,
    },
    /// The USB unit could not be chosen or opened.
    #[error(transparent)]
    Usb(#[from] UsbError),
    /// The device path could not be opened.
    #[error(transparent)]
    Serial(#[from] TransportError),
}

/// Checks an RS-232 baud rate against the manual's three.
pub fn check_rs232_baud(baud: u32) -> Result<u32, PortError> {
    if RS232_BAUDS.contains(&baud) {
        Ok(baud)
    } else {
        Err(PortError::Baud { baud })
    }
}

/// Opens the port `spec` names for a link: the one function every caller (the
/// CLI's `device probe` / `record` / `stream`, the studio) opens a Liberty with.
///
/// - `usb` / `usb:BUS:ADDR`: the unit's bulk endpoints through `nusb` (the link must be USB).
/// - a path with [`Link::Rs232`]: a serial port at one of [`RS232_BAUDS`], 8N1, no handshake.
/// - a path with [`Link::Usb`]: a tty a kernel driver made for a unit on USB, or a
///   pseudo-terminal (the simulated Liberty's): opened as a serial port, where the
///   baud means nothing.
pub fn open(spec: &str, link: Link) -> Result<Box<dyn Transport>, PortError> {
    match (PortSpec::parse(spec)?, link) {
        (PortSpec::Usb(_), Link::Rs232 { .. }) => Err(PortError::UsbIsNotRs232 {
            spec: spec.to_owned(),
        }),
        (PortSpec::Usb(at), Link::Usb) => Ok(Box::new(usb::open(at.as_ref())?)),
        (PortSpec::Path(path), Link::Rs232 { baud }) => {
            let baud = check_rs232_baud(baud)?;
            Ok(Box::new(SerialTransport::open(&path, baud)?))
        }
        (PortSpec::Path(path), Link::Usb) => {
            Ok(Box::new(SerialTransport::open(&path, DEFAULT_RS232_BAUD)?))
        }
    }
}

/// One port a user can choose a Liberty from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortEntry {
    /// What to give as the port (`/dev/ttyUSB0`, `usb:1:14`).
    pub spec: String,
    /// What it is, in words.
    pub description: String,
    /// Whether it can be opened as it is (a unit waiting for firmware cannot).
    pub usable: bool,
}

impl fmt::Display for PortEntry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}\t{}", self.spec, self.description)
    }
}

/// Every port a Liberty may be on: the serial ports (USB-serial adapters first),
/// then the Polhemus devices on USB. The second part says why USB could not be
/// listed, when it could not (the serial ports are still listed).
pub fn list() -> (Vec<PortEntry>, Option<String>) {
    let mut entries: Vec<PortEntry> = crate::transport::available_ports()
        .into_iter()
        .map(|spec| PortEntry {
            spec,
            description: "serial port (RS-232, or a tty made for a USB device)".to_owned(),
            usable: true,
        })
        .collect();
    let problem = match usb::list_units() {
        Ok(units) => {
            entries.extend(units.iter().map(usb_entry));
            None
        }
        Err(e) => Some(e.to_string()),
    };
    (entries, problem)
}

/// A USB unit as a port entry.
pub fn usb_entry(unit: &usb::UsbUnit) -> PortEntry {
    let state = match unit.state() {
        usb::UnitState::Ready => "ready".to_owned(),
        usb::UnitState::NeedsFirmware => format!(
            "waiting for its firmware: {}",
            usb::firmware_advice(&unit.at)
        ),
        usb::UnitState::Other => "not a Liberty v2".to_owned(),
    };
    let kind = if unit.state() == usb::UnitState::Other {
        "Polhemus device"
    } else {
        "Liberty"
    };
    let mut names = String::new();
    if let Some(p) = &unit.product {
        names = format!(", {p}");
    }
    if let Some(s) = &unit.serial {
        names = format!("{names}, serial {s}");
    }
    let description = format!(
        "{kind} on USB ({:04x}:{:04x}{names}), {state}",
        usb::VENDOR_ID,
        unit.product_id
    );
    PortEntry {
        spec: unit.spec(),
        description,
        usable: unit.state() == usb::UnitState::Ready,
    }
}
