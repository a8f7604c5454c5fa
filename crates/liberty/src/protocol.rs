//! The Liberty host commands and their bytes (manual Rev. H, §2.2-2.5, pp. 17-78).
//!
//! A command is a letter (or its control code), an optional station (`1`-`16`
//! or `*`), comma-separated parameters and a carriage return; `P` alone is sent
//! without the CR (p. 63). [`Command::to_bytes`] is the only place the driver
//! spells a command; the simulated Liberty parses what it receives on its own,
//! so that the two can disagree and the conformance suite (`tests/conformance.rs`)
//! holds both to the manual's bytes.

use phalanx_core::sample::{MAX_STATION, Station};
use std::fmt;
use std::fmt::Write as _;

/// The control code of a command letter (`letter & 0x1F`, e.g. `^V` = 0x16, p. 17).
pub const fn control(letter: u8) -> u8 {
    letter & 0x1F
}

/// `^B`: un-boresight (p. 49).
pub const UNBORESIGHT: u8 = control(b'B');
/// `^D`: compensation map information (p. 65).
pub const MAP_INFO: u8 = control(b'D');
/// `^E`: echo mode (p. 50).
pub const ECHO: u8 = control(b'E');
/// `^K`: save the operational configuration into a slot (p. 67).
pub const SAVE_CONFIG: u8 = control(b'K');
/// `^O`: RS-232 port configuration (p. 51).
pub const RS232_CONFIG: u8 = control(b'O');
/// `^R`: reset the alignment frame (p. 53).
pub const RESET_ALIGNMENT: u8 = control(b'R');
/// `^T`: built-in-test errors (p. 68).
pub const BIT_ERRORS: u8 = control(b'T');
/// `^U`: active station state (p. 54).
pub const STATION_ENABLE: u8 = control(b'U');
/// `^V`: WhoAmI (p. 71).
pub const WHO_AM_I: u8 = control(b'V');
/// `^W`: set the start-up configuration (p. 73).
pub const SET_STARTUP_CONFIG: u8 = control(b'W');
/// `^X`: operational configuration IDs (p. 57).
pub const CONFIG_ID: u8 = control(b'X');
/// `^Y`: initialise the system, as a power cycle (p. 74).
pub const REINITIALIZE: u8 = control(b'Y');
/// `^Z`: read an operational configuration (p. 75).
pub const READ_CONFIG: u8 = control(b'Z');
/// `@B`'s initiating command byte in replies: `'@'`, as its ASCII reply shows (p. 60).
pub const USB_BUFFERING: u8 = b'@';

/// Which stations a command addresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// Every station (`*`, the station wildcard of p. 18).
    All,
    /// One station, 1 to 16.
    One(Station),
}

impl Target {
    /// Whether this target includes a station.
    pub fn includes(self, station: Station) -> bool {
        match self {
            Target::All => true,
            Target::One(s) => s == station,
        }
    }
}

impl fmt::Display for Target {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Target::All => f.write_str("*"),
            Target::One(s) => write!(f, "{s}"),
        }
    }
}

/// Output format (`F`, p. 29).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Format {
    /// `F0`: text records (the power-on default).
    #[default]
    Ascii,
    /// `F1`: binary records.
    Binary,
}

/// Position units (`U`, p. 42).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Units {
    /// `U0`: inches (the power-on default).
    #[default]
    Inches,
    /// `U1`: centimetres.
    Centimetres,
}

impl Units {
    /// Millimetres per unit: 25.4 for inches, 10 for centimetres.
    pub fn mm_per_unit(self) -> f64 {
        match self {
            Units::Inches => 25.4,
            Units::Centimetres => 10.0,
        }
    }

    /// The parameter of `U`: 0 or 1.
    pub fn code(self) -> u8 {
        u8::from(self == Units::Centimetres)
    }

    /// `in` or `cm` (FORMATS.md `device_settings.units`).
    pub fn name(self) -> &'static str {
        match self {
            Units::Inches => "in",
            Units::Centimetres => "cm",
        }
    }
}

/// Sampling rate (`R`, p. 41): the Liberty has no other rates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Rate {
    /// `R3`: 120 Hz.
    Hz120,
    /// `R4`: 240 Hz (the power-on default).
    #[default]
    Hz240,
}

impl Rate {
    /// Frames per second.
    pub fn hz(self) -> u32 {
        match self {
            Rate::Hz120 => 120,
            Rate::Hz240 => 240,
        }
    }

    /// The parameter of the `R` command: 3 or 4.
    pub fn code(self) -> u8 {
        match self {
            Rate::Hz120 => 3,
            Rate::Hz240 => 4,
        }
    }

    /// The rate of an `R` parameter (3 or 4).
    pub fn from_code(code: i64) -> Option<Self> {
        match code {
            3 => Some(Rate::Hz120),
            4 => Some(Rate::Hz240),
            _ => None,
        }
    }

    /// The rate of a frequency in Hz (120 or 240).
    pub fn from_hz(hz: u32) -> Option<Self> {
        match hz {
            120 => Some(Rate::Hz120),
            240 => Some(Rate::Hz240),
            _ => None,
        }
    }
}

/// One item of a station's output list (table 2-19, p. 39), by its Liberty code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Item {
    /// 0: one space byte.
    Space,
    /// 1: CR LF.
    CrLf,
    /// 2: position, 3 × FL.
    Position,
    /// 3: position, extended precision (FL in binary too).
    PositionExtended,
    /// 4: Euler angles az, el, roll in degrees, 3 × FL.
    Euler,
    /// 5: Euler angles, extended precision.
    EulerExtended,
    /// 6: direction cosine matrix, 9 × FL: the sensor's x, y, z axes in turn
    /// (the columns of the attitude matrix of p. 10).
    DirectionCosines,
    /// 7: quaternion q0 (scalar) to q3, 4 × FL (p. 15).
    Quaternion,
    /// 8: timestamp, DW milliseconds since start or `Q`.
    Timestamp,
    /// 9: frame count, DW since start or `Q`.
    FrameCount,
    /// 10: stylus switch flag, I.
    StylusFlag,
    /// 11: the unit's distortion level 0, 1 or 2, I.
    Distortion,
    /// 12: external sync detected 0 or 1, I.
    ExternalSync,
}

impl Item {
    /// Every item, by code.
    pub const ALL: [Item; 13] = [
        Item::Space,
        Item::CrLf,
        Item::Position,
        Item::PositionExtended,
        Item::Euler,
        Item::EulerExtended,
        Item::DirectionCosines,
        Item::Quaternion,
        Item::Timestamp,
        Item::FrameCount,
        Item::StylusFlag,
        Item::Distortion,
        Item::ExternalSync,
    ];

    /// The Liberty code of the item.
    pub fn code(self) -> u8 {
        match self {
            Item::Space => 0,
            Item::CrLf => 1,
            Item::Position => 2,
            Item::PositionExtended => 3,
            Item::Euler => 4,
            Item::EulerExtended => 5,
            Item::DirectionCosines => 6,
            Item::Quaternion => 7,
            Item::Timestamp => 8,
            Item::FrameCount => 9,
            Item::StylusFlag => 10,
            Item::Distortion => 11,
            Item::ExternalSync => 12,
        }
    }

    /// The item of a code; `None` for codes that name no item.
    pub fn from_code(code: i64) -> Option<Self> {
        usize::try_from(code)
            .ok()
            .and_then(|i| Item::ALL.get(i))
            .copied()
    }

    /// Bytes the item takes in a binary record.
    pub fn binary_len(self) -> usize {
        match self {
            Item::Space => 1,
            Item::CrLf => 2,
            Item::Position | Item::PositionExtended | Item::Euler | Item::EulerExtended => 12,
            Item::DirectionCosines => 36,
            Item::Quaternion => 16,
            Item::Timestamp
            | Item::FrameCount
            | Item::StylusFlag
            | Item::Distortion
            | Item::ExternalSync => 4,
        }
    }
}

/// The longest P&O record a unit accepts an output list for, bytes (p. 39).
pub const MAX_RECORD_LEN: usize = 1000;
/// The most items the binary `O` query reply holds (table 2-21, p. 40).
pub const MAX_ITEMS: usize = 20;

/// A station's output list: the items of each record, in order.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct OutputList(Vec<Item>);

impl OutputList {
    /// A list of items.
    pub fn new(items: impl IntoIterator<Item = Item>) -> Self {
        Self(items.into_iter().collect())
    }

    /// The power-on list, `2,4,1`: position, Euler angles, CR LF (p. 39).
    pub fn power_on() -> Self {
        Self::new([Item::Position, Item::Euler, Item::CrLf])
    }

    /// The list the driver asks for without the distortion item: frame count,
    /// timestamp, position, Euler angles.
    pub fn capture() -> Self {
        Self::new([
            Item::FrameCount,
            Item::Timestamp,
            Item::Position,
            Item::Euler,
        ])
    }

    /// The driver's list with the unit's distortion level (item 11) last.
    pub fn capture_with_distortion() -> Self {
        Self::new([
            Item::FrameCount,
            Item::Timestamp,
            Item::Position,
            Item::Euler,
            Item::Distortion,
        ])
    }

    /// The items.
    pub fn items(&self) -> &[Item] {
        &self.0
    }

    /// The item codes.
    pub fn codes(&self) -> Vec<u8> {
        self.0.iter().map(|i| i.code()).collect()
    }

    /// Bytes of a binary record's payload (header excluded).
    pub fn payload_len(&self) -> usize {
        self.0.iter().map(|i| i.binary_len()).sum()
    }

    /// Bytes of a whole binary record, header included.
    pub fn record_len(&self) -> usize {
        crate::record::HEADER_LEN + self.payload_len()
    }

    /// Whether the list holds an item.
    pub fn contains(&self, item: Item) -> bool {
        self.0.contains(&item)
    }
}

impl fmt::Display for OutputList {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let codes: Vec<String> = self.0.iter().map(|i| i.code().to_string()).collect();
        f.write_str(&codes.join(","))
    }
}

/// Which counter `Q` zeroes (p. 64).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ClockReset {
    /// `Q0`: frame count and timestamp.
    Both,
    /// `Q1`: frame count only.
    FrameCount,
    /// `Q2`: timestamp only.
    Timestamp,
}

/// A host command of the manual's command set (table p. 21).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Command {
    /// `P`: one record per active station; also stops continuous output. No CR (p. 63).
    Single,
    /// `C`: continuous output at the sampling rate (p. 62).
    Continuous,
    /// `F0` / `F1` (p. 29).
    SetFormat(Format),
    /// `F`: asks for the output format.
    QueryFormat,
    /// `U0` / `U1` (p. 42).
    SetUnits(Units),
    /// `U`: asks for the units.
    QueryUnits,
    /// `R3` / `R4` (p. 41).
    SetRate(Rate),
    /// `R{code}` with any code (to exercise the error a Liberty gives).
    SetRateCode(u8),
    /// `R`: asks for the rate.
    QueryRate,
    /// `O{st},i1,i2,…` (p. 39).
    SetOutputList(Target, OutputList),
    /// `O{st}`: asks for a station's output list.
    QueryOutputList(Station),
    /// `H{st},x,y,z`: the hemisphere's zenith; `(0,0,0)` turns on hemisphere tracking (p. 33).
    SetHemisphere(Target, [f64; 3]),
    /// `H{st}`: asks for a station's hemisphere.
    QueryHemisphere(Station),
    /// `X F,FLow,FHigh,FACTOR`: the position filter; `X0,1,0,0` turns it off (p. 44).
    PositionFilter([f64; 4]),
    /// `X`: asks for the position filter.
    QueryPositionFilter,
    /// `Y F,FLow,FHigh,FACTOR`: the attitude filter; `Y0,1,0,0` turns it off (p. 46).
    AttitudeFilter([f64; 4]),
    /// `Y`: asks for the attitude filter.
    QueryAttitudeFilter,
    /// `B{st},az,el,roll,0`: boresight to these reference angles (p. 26).
    Boresight(Target, [f64; 3]),
    /// `^B{st}`: un-boresight (p. 49).
    Unboresight(Target),
    /// `A{st},Ox,Oy,Oz,Xx,Xy,Xz,Yx,Yy,Yz` (p. 24).
    SetAlignment(Target, [f64; 9]),
    /// `^R{st}`: the source frame again (p. 53).
    ResetAlignment(Target),
    /// `G az,el,roll`: the source mounting frame (p. 31).
    SetMountingFrame([f64; 3]),
    /// `G`: asks for the source mounting frame.
    QueryMountingFrame,
    /// `L{st},m`: stylus button function, 0 marker, 1 point/track (p. 35).
    StylusMode(Target, u8),
    /// `^E0` / `^E1`: echo mode (p. 50).
    SetEcho(bool),
    /// `^E`: asks for the echo mode.
    QueryEcho,
    /// `@B0` / `@B1`: USB buffering (p. 59).
    SetUsbBuffering(bool),
    /// `@B`: asks for the USB buffering mode.
    QueryUsbBuffering,
    /// `^U{st},0|1`: disable or enable a station (p. 54).
    EnableStation(Target, bool),
    /// `^U0,hex`: the enabled-station bitmap (p. 54).
    SetStationMap(u16),
    /// `^U0`: asks for the detected and active station bitmaps.
    QueryStations,
    /// `^V`: WhoAmI (p. 71).
    WhoAmI,
    /// `^T`: the start-up built-in-test errors (p. 68).
    BitErrors,
    /// `^X string`: names the current configuration (p. 57).
    SetConfigId(String),
    /// `^X`: asks for the configuration IDs.
    QueryConfigIds,
    /// `^K n`: saves the current configuration into slot 1-3 (p. 67).
    SaveConfig(u8),
    /// `^W n`: the configuration used at start-up, 0 factory, 1-3 saved (p. 73).
    SetStartupConfig(u8),
    /// `^Z[n]`: reads a configuration (p. 75).
    ReadConfig(Option<u8>),
    /// `^Y`: re-initialise as a power cycle; the unit then self-tests (p. 74).
    Reinitialize,
    /// `Q0` / `Q1` / `Q2`: zero the frame count and/or the timestamp (p. 64).
    ResetClock(ClockReset),
}

/// A number as the manual's examples write it (p. 18 accepts `3`, `3.`, `3.0`,
/// `3.0E+00`): whole numbers without a fraction, others in shortest form.
fn num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

fn join(values: &[f64]) -> String {
    values.iter().map(|v| num(*v)).collect::<Vec<_>>().join(",")
}

impl Command {
    /// The bytes sent to the unit.
    ///
    /// ```
    /// use phalanx_liberty::protocol::{Command, OutputList, Target};
    /// assert_eq!(Command::SetOutputList(Target::All, OutputList::power_on()).to_bytes(), b"O*,2,4,1\r");
    /// assert_eq!(Command::WhoAmI.to_bytes(), b"\x16\r");
    /// assert_eq!(Command::Single.to_bytes(), b"P");
    /// ```
    pub fn to_bytes(&self) -> Vec<u8> {
        let c = |code: u8| char::from(code);
        let text = match self {
            Command::Single => return b"P".to_vec(),
            Command::Continuous => "C".to_owned(),
            Command::SetFormat(Format::Ascii) => "F0".to_owned(),
            Command::SetFormat(Format::Binary) => "F1".to_owned(),
            Command::QueryFormat => "F".to_owned(),
            Command::SetUnits(u) => format!("U{}", u.code()),
            Command::QueryUnits => "U".to_owned(),
            Command::SetRate(rate) => format!("R{}", rate.code()),
            Command::SetRateCode(code) => format!("R{code}"),
            Command::QueryRate => "R".to_owned(),
            Command::SetOutputList(t, list) => format!("O{t},{list}"),
            Command::QueryOutputList(s) => format!("O{s}"),
            Command::SetHemisphere(t, h) => format!("H{t},{}", join(h)),
            Command::QueryHemisphere(s) => format!("H{s}"),
            Command::PositionFilter(f) => format!("X{}", join(f)),
            Command::QueryPositionFilter => "X".to_owned(),
            Command::AttitudeFilter(f) => format!("Y{}", join(f)),
            Command::QueryAttitudeFilter => "Y".to_owned(),
            Command::Boresight(t, a) => format!("B{t},{},0", join(a)),
            Command::Unboresight(t) => format!("{}{t}", c(UNBORESIGHT)),
            Command::SetAlignment(t, a) => format!("A{t},{}", join(a)),
            Command::ResetAlignment(t) => format!("{}{t}", c(RESET_ALIGNMENT)),
            Command::SetMountingFrame(g) => format!("G{}", join(g)),
            Command::QueryMountingFrame => "G".to_owned(),
            Command::StylusMode(t, m) => format!("L{t},{m}"),
            Command::SetEcho(on) => format!("{}{}", c(ECHO), u8::from(*on)),
            Command::QueryEcho => c(ECHO).to_string(),
            Command::SetUsbBuffering(on) => format!("@B{}", u8::from(*on)),
            Command::QueryUsbBuffering => "@B".to_owned(),
            Command::EnableStation(t, on) => format!("{}{t},{}", c(STATION_ENABLE), u8::from(*on)),
            Command::SetStationMap(map) => format!("{}0,{map:x}", c(STATION_ENABLE)),
            Command::QueryStations => format!("{}0", c(STATION_ENABLE)),
            Command::WhoAmI => c(WHO_AM_I).to_string(),
            Command::BitErrors => c(BIT_ERRORS).to_string(),
            Command::SetConfigId(id) => format!("{}{id}", c(CONFIG_ID)),
            Command::QueryConfigIds => c(CONFIG_ID).to_string(),
            Command::SaveConfig(n) => format!("{}{n}", c(SAVE_CONFIG)),
            Command::SetStartupConfig(n) => format!("{}{n}", c(SET_STARTUP_CONFIG)),
            Command::ReadConfig(None) => c(READ_CONFIG).to_string(),
            Command::ReadConfig(Some(n)) => format!("{}{n}", c(READ_CONFIG)),
            Command::Reinitialize => c(REINITIALIZE).to_string(),
            Command::ResetClock(ClockReset::Both) => "Q0".to_owned(),
            Command::ResetClock(ClockReset::FrameCount) => "Q1".to_owned(),
            Command::ResetClock(ClockReset::Timestamp) => "Q2".to_owned(),
        };
        let mut bytes = text.into_bytes();
        bytes.push(b'\r');
        bytes
    }

    /// The initiating-command byte of the unit's reply or error record: the
    /// upper-case letter, the control code, or `'@'` for `@B`.
    pub fn reply_byte(&self) -> u8 {
        let first = self.to_bytes()[0];
        if first == b'@' {
            USB_BUFFERING
        } else {
            first.to_ascii_uppercase()
        }
    }

    /// The command as a person reads it: control codes as `^V`, no CR.
    pub fn printable(&self) -> String {
        printable(&self.to_bytes())
    }
}

/// Bytes as a person reads them: control codes as `^V`, CR and LF dropped.
pub fn printable(bytes: &[u8]) -> String {
    let mut out = String::new();
    for &b in bytes {
        match b {
            b'\r' | b'\n' => {}
            0x00..=0x1F => {
                out.push('^');
                out.push(char::from(b | 0x40));
            }
            0x20..=0x7E => out.push(char::from(b)),
            _ => {
                let _ = write!(out, "\\x{b:02X}");
            }
        }
    }
    out
}

/// A station number is valid (1 to 16).
pub fn station_in_range(station: u32) -> bool {
    (1..=u32::from(MAX_STATION)).contains(&station)
}

/// The error codes of a refused command (table p. 22), each with the manual's
/// text, which is also what the unit sends after an error header (p. 20).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorCode {
    /// 1.
    InvalidCommand,
    /// 2.
    InvalidStation,
    /// 3.
    InvalidParameter,
    /// 4.
    TooFewParameters,
    /// 5.
    TooManyParameters,
    /// 6.
    ParameterBelowLimit,
    /// 7.
    ParameterAboveLimit,
    /// 8-14: a board or processor failed to start, with its code.
    Initialisation(u8),
    /// 15.
    Memory,
    /// 16.
    CommandTooLong,
    /// 17.
    UthMode,
    /// 18.
    SourceProm,
    /// 19.
    ReadOnly,
    /// 20.
    Message,
    /// 21.
    Map,
    /// 22.
    SensorSync,
    /// 23.
    FirmwareIncompatible,
    /// 24.
    FirmwareOutdated,
    /// Any other code (the manual lists 1-24).
    Other(u8),
}

/// The manual's text of each code 1-24 (p. 22).
const ERROR_TEXTS: [&str; 24] = [
    "Invalid Command",
    "Invalid Station",
    "Invalid Parameter",
    "Too Few Parameters",
    "Too Many Parameters",
    "Parameter Below Limit",
    "Parameter Above Limit",
    "Communication Failure with Sensor Processor Board",
    "Error Initiating Sensor Processor 1",
    "Error Initiating Sensor Processor 2",
    "Error Initiating Sensor Processor 3",
    "Error Initiating Sensor Processor 4",
    "No Sensor Processors Detected",
    "Error Initiating Source Processor",
    "Memory Allocation Error",
    "Excessive Command Characters Entered",
    "You must exit UTH mode to send this command",
    "Error reading source prom. Using Defaults",
    "This is a read only command",
    "Non-fatal text message",
    "Error loading map",
    "Error Synchronizing Sensors",
    "FW incompat with IO Proc Code - UPGRADE REQUIRED",
    "Outdated IO Processor Code - Upgrade Recommended",
];

impl ErrorCode {
    /// The code of an error byte.
    pub fn from_byte(code: u8) -> Self {
        match code {
            1 => ErrorCode::InvalidCommand,
            2 => ErrorCode::InvalidStation,
            3 => ErrorCode::InvalidParameter,
            4 => ErrorCode::TooFewParameters,
            5 => ErrorCode::TooManyParameters,
            6 => ErrorCode::ParameterBelowLimit,
            7 => ErrorCode::ParameterAboveLimit,
            8..=14 => ErrorCode::Initialisation(code),
            15 => ErrorCode::Memory,
            16 => ErrorCode::CommandTooLong,
            17 => ErrorCode::UthMode,
            18 => ErrorCode::SourceProm,
            19 => ErrorCode::ReadOnly,
            20 => ErrorCode::Message,
            21 => ErrorCode::Map,
            22 => ErrorCode::SensorSync,
            23 => ErrorCode::FirmwareIncompatible,
            24 => ErrorCode::FirmwareOutdated,
            other => ErrorCode::Other(other),
        }
    }

    /// The byte of the code.
    pub fn byte(self) -> u8 {
        match self {
            ErrorCode::InvalidCommand => 1,
            ErrorCode::InvalidStation => 2,
            ErrorCode::InvalidParameter => 3,
            ErrorCode::TooFewParameters => 4,
            ErrorCode::TooManyParameters => 5,
            ErrorCode::ParameterBelowLimit => 6,
            ErrorCode::ParameterAboveLimit => 7,
            ErrorCode::Initialisation(c) | ErrorCode::Other(c) => c,
            ErrorCode::Memory => 15,
            ErrorCode::CommandTooLong => 16,
            ErrorCode::UthMode => 17,
            ErrorCode::SourceProm => 18,
            ErrorCode::ReadOnly => 19,
            ErrorCode::Message => 20,
            ErrorCode::Map => 21,
            ErrorCode::SensorSync => 22,
            ErrorCode::FirmwareIncompatible => 23,
            ErrorCode::FirmwareOutdated => 24,
        }
    }

    /// The manual's text of the code (p. 22), `"unknown error"` beyond 24.
    pub fn text(self) -> &'static str {
        usize::from(self.byte())
            .checked_sub(1)
            .and_then(|i| ERROR_TEXTS.get(i))
            .copied()
            .unwrap_or("unknown error")
    }

    /// The code whose text a line of ASCII output is (an ASCII error response
    /// carries no header, only the text, p. 20): compared without case, blanks
    /// and dashes, so that a unit's wording of "–" or spacing does not matter.
    pub fn from_text(line: &str) -> Option<Self> {
        let key = |s: &str| -> String {
            s.chars()
                .filter(char::is_ascii_alphanumeric)
                .map(|c| c.to_ascii_lowercase())
                .collect()
        };
        let wanted = key(line);
        if wanted.is_empty() {
            return None;
        }
        ERROR_TEXTS
            .iter()
            .position(|t| key(t) == wanted)
            .and_then(|i| u8::try_from(i + 1).ok())
            .map(Self::from_byte)
    }
}

impl fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "error {} ({})", self.byte(), self.text())
    }
}

/// Whether a byte is one of the runtime letters that mark a P&O record suspect
/// (table p. 22, appendix C-4): `a`-`g`, `A`-`G` (source axis failures, upper
/// case with start-up BIT errors too), `I` (BIT errors), `u` (position outside
/// the mapped area).
pub fn is_runtime_letter(byte: u8) -> bool {
    matches!(byte, b'a'..=b'g' | b'A'..=b'G' | b'u' | b'I')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_spell_as_the_manual() {
        assert_eq!(Command::Continuous.to_bytes(), b"C\r");
        assert_eq!(Command::SetFormat(Format::Binary).to_bytes(), b"F1\r");
        assert_eq!(Command::SetUnits(Units::Centimetres).to_bytes(), b"U1\r");
        assert_eq!(Command::SetRate(Rate::Hz120).to_bytes(), b"R3\r");
        assert_eq!(
            Command::SetHemisphere(Target::One(1), [0.0, 0.0, 1.0]).to_bytes(),
            b"H1,0,0,1\r"
        );
        assert_eq!(
            Command::SetHemisphere(Target::All, [0.0, 0.0, -0.5]).to_bytes(),
            b"H*,0,0,-0.5\r"
        );
        assert_eq!(Command::QueryStations.to_bytes(), b"\x150\r");
        assert_eq!(Command::SetStationMap(0x15).to_bytes(), b"\x150,15\r");
        assert_eq!(
            Command::EnableStation(Target::One(3), false).to_bytes(),
            b"\x153,0\r"
        );
        assert_eq!(Command::Reinitialize.to_bytes(), b"\x19\r");
        assert_eq!(
            Command::PositionFilter([0.0, 1.0, 0.0, 0.0]).to_bytes(),
            b"X0,1,0,0\r"
        );
        assert_eq!(
            Command::AttitudeFilter([0.2, 0.2, 0.8, 0.95]).to_bytes(),
            b"Y0.2,0.2,0.8,0.95\r"
        );
        assert_eq!(
            Command::SetOutputList(Target::One(16), OutputList::capture()).to_bytes(),
            b"O16,9,8,2,4\r"
        );
        assert_eq!(Command::SetUsbBuffering(false).to_bytes(), b"@B0\r");
        assert_eq!(Command::SetEcho(false).to_bytes(), b"\x050\r");
        assert_eq!(
            Command::ResetClock(ClockReset::FrameCount).to_bytes(),
            b"Q1\r"
        );
        assert_eq!(Command::QueryUsbBuffering.reply_byte(), b'@');
        assert_eq!(Command::QueryStations.reply_byte(), STATION_ENABLE);
        assert_eq!(Command::QueryHemisphere(2).reply_byte(), b'H');
        assert_eq!(Command::WhoAmI.printable(), "^V");
    }

    #[test]
    fn item_codes_round_trip_and_sizes_match_table_2_19() {
        for code in 0..20 {
            if let Some(item) = Item::from_code(code) {
                assert_eq!(i64::from(item.code()), code);
            }
        }
        assert!(Item::from_code(13).is_none());
        assert!(Item::from_code(-1).is_none());
        assert_eq!(
            OutputList::new([Item::Position, Item::Euler]).record_len(),
            32
        );
        assert_eq!(OutputList::capture().record_len(), 40);
        assert_eq!(OutputList::capture_with_distortion().record_len(), 44);
    }

    #[test]
    fn error_texts_name_their_codes() {
        assert_eq!(ErrorCode::from_byte(3).text(), "Invalid Parameter");
        assert_eq!(
            ErrorCode::from_text("  invalid parameter\r"),
            Some(ErrorCode::InvalidParameter)
        );
        assert_eq!(
            ErrorCode::from_text("FW incompat with IO Proc Code – UPGRADE REQUIRED"),
            Some(ErrorCode::FirmwareIncompatible)
        );
        assert_eq!(ErrorCode::from_text("LIBERTY Ready!"), None);
        for code in 1..=24 {
            let e = ErrorCode::from_byte(code);
            assert_eq!(e.byte(), code);
            assert_eq!(ErrorCode::from_text(e.text()), Some(e));
        }
    }
}
