//! The Liberty host commands and their bytes (LIBERTY.md, "Commands").
//!
//! A command is a letter (or the letter's control code), an optional station
//! (`1`-`16` or `*`), comma-separated parameters and a carriage return; `P` alone
//! is sent without the CR. [`Command::to_bytes`] is the only place that knows
//! the spelling, so the driver and the simulated Liberty cannot disagree.

use phalanx_core::sample::{MAX_STATION, Station};
use std::fmt;

/// The control code of a command letter (`letter & 0x1F`, e.g. `^V` = 0x16).
pub const fn control(letter: u8) -> u8 {
    letter & 0x1F
}

/// The command byte of `WhoAmI` (`^V`), also the command byte of its binary reply.
pub const WHO_AM_I: u8 = control(b'V');
/// The command byte of the station enable / station map command (`^U`).
pub const STATION_ENABLE: u8 = control(b'U');
/// The command byte of the built-in-test query (`^T`).
pub const BIT_ERRORS: u8 = control(b'T');
/// The command byte of re-initialisation (`^Y`).
pub const REINITIALIZE: u8 = control(b'Y');
/// The command byte of boresight removal (`^B`).
pub const UNBORESIGHT: u8 = control(b'B');
/// The command byte of alignment reset (`^R`).
pub const RESET_ALIGNMENT: u8 = control(b'R');

/// Which stations a command addresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// Every station (`*`).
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

/// Output format (`F`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Format {
    /// `F0`: text records (the power-on state).
    #[default]
    Ascii,
    /// `F1`: binary records.
    Binary,
}

/// Position units (`U`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Units {
    /// `U0`: inches (the power-on state).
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
}

/// Sampling rate (`R`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Rate {
    /// `R3`: 120 Hz.
    Hz120,
    /// `R4`: 240 Hz (the power-on state).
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

    /// The rate of an `R` parameter; `None` for codes the simulated Liberty rejects.
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            3 => Some(Rate::Hz120),
            4 => Some(Rate::Hz240),
            _ => None,
        }
    }
}

/// One item of a station's output list (`O`), by its Liberty code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Item {
    /// 0: one space byte.
    Space,
    /// 1: CR LF.
    CrLf,
    /// 2: position, 3 × f32.
    Position,
    /// 3: position, extended precision (still f32 in binary).
    PositionExtended,
    /// 4: Euler angles az, el, roll in degrees, 3 × f32.
    Euler,
    /// 5: Euler angles, extended precision (still f32 in binary).
    EulerExtended,
    /// 6: direction cosines, 9 × f32 (order uncertain: phalanx uses the rows of `R`).
    DirectionCosines,
    /// 7: quaternion w, x, y, z, 4 × f32.
    Quaternion,
    /// 8: timestamp, u32 milliseconds.
    Timestamp,
    /// 9: frame count, u32.
    FrameCount,
    /// 10: stylus switch flag, 4 bytes.
    StylusFlag,
    /// 11: distortion level, 4 bytes.
    Distortion,
    /// 12: external sync (rejected by the simulated Liberty).
    ExternalSync,
    /// 14: digital I/O (rejected by the simulated Liberty).
    DigitalIo,
}

impl Item {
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
            Item::DigitalIo => 14,
        }
    }

    /// The item of a code; `None` for codes that name no item.
    pub fn from_code(code: u32) -> Option<Self> {
        Some(match code {
            0 => Item::Space,
            1 => Item::CrLf,
            2 => Item::Position,
            3 => Item::PositionExtended,
            4 => Item::Euler,
            5 => Item::EulerExtended,
            6 => Item::DirectionCosines,
            7 => Item::Quaternion,
            8 => Item::Timestamp,
            9 => Item::FrameCount,
            10 => Item::StylusFlag,
            11 => Item::Distortion,
            12 => Item::ExternalSync,
            14 => Item::DigitalIo,
            _ => return None,
        })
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
            | Item::ExternalSync
            | Item::DigitalIo => 4,
        }
    }
}

/// A station's output list: the items of each record, in order.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct OutputList(Vec<Item>);

impl OutputList {
    /// A list of items.
    pub fn new(items: impl IntoIterator<Item = Item>) -> Self {
        Self(items.into_iter().collect())
    }

    /// The power-on list, `2,4,1`: position, Euler angles, CR LF.
    pub fn power_on() -> Self {
        Self::new([Item::Position, Item::Euler, Item::CrLf])
    }

    /// The list the driver asks for: frame count, timestamp, position, Euler angles.
    pub fn capture() -> Self {
        Self::new([
            Item::FrameCount,
            Item::Timestamp,
            Item::Position,
            Item::Euler,
        ])
    }

    /// The items.
    pub fn items(&self) -> &[Item] {
        &self.0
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

/// A host command of LIBERTY.md.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Command {
    /// `P`: one record per active station; also stops continuous output. No CR.
    Single,
    /// `C`: continuous output at the sampling rate.
    Continuous,
    /// `F0` / `F1`.
    SetFormat(Format),
    /// `F`: asks for the output format.
    QueryFormat,
    /// `U0` / `U1`.
    SetUnits(Units),
    /// `R3` / `R4`.
    SetRate(Rate),
    /// `R{code}` with any code (to exercise the error a Liberty gives).
    SetRateCode(u8),
    /// `O{st},i1,i2,…`.
    SetOutputList(Target, OutputList),
    /// `H{st},x,y,z`; `(0,0,0)` turns on hemisphere tracking.
    SetHemisphere(Target, [f64; 3]),
    /// `B{st},az,el,roll` (degrees).
    Boresight(Target, [f64; 3]),
    /// `^B{st}`.
    Unboresight(Target),
    /// `A{st},Ox,Oy,Oz,Xx,Xy,Xz,Yx,Yy,Yz` (origin, a point on +X, a point on +Y; current units).
    SetAlignment(Target, [f64; 9]),
    /// `^R{st}`.
    ResetAlignment(Target),
    /// `X…`: position filter (sensitivity, low, high, max transition).
    PositionFilter([f64; 4]),
    /// `Y…`: attitude filter (sensitivity, low, high, max transition).
    AttitudeFilter([f64; 4]),
    /// `L{st},m`: stylus mode (0 marker, 1 point).
    StylusMode(Target, u8),
    /// `^U{st},0|1`: disable or enable a station.
    EnableStation(Target, bool),
    /// `^U0`: asks for the detected and active station maps.
    QueryStations,
    /// `^V`: `WhoAmI`.
    WhoAmI,
    /// `^T`: built-in-test errors.
    BitErrors,
    /// `^Y`: re-initialise (the unit is silent for about 10 s).
    Reinitialize,
    /// `Q`: reset the frame counter and timestamp.
    ResetClock,
}

fn num(v: f64) -> String {
    // Shortest text that parses back to the same f64; integers without ".0".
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
        let text = match self {
            Command::Single => return b"P".to_vec(),
            Command::Continuous => "C".to_owned(),
            Command::SetFormat(Format::Ascii) => "F0".to_owned(),
            Command::SetFormat(Format::Binary) => "F1".to_owned(),
            Command::QueryFormat => "F".to_owned(),
            Command::SetUnits(Units::Inches) => "U0".to_owned(),
            Command::SetUnits(Units::Centimetres) => "U1".to_owned(),
            Command::SetRate(rate) => format!("R{}", rate.code()),
            Command::SetRateCode(code) => format!("R{code}"),
            Command::SetOutputList(t, list) => {
                let codes: Vec<String> =
                    list.items().iter().map(|i| i.code().to_string()).collect();
                format!("O{t},{}", codes.join(","))
            }
            Command::SetHemisphere(t, h) => format!("H{t},{}", join(h)),
            Command::Boresight(t, a) => format!("B{t},{}", join(a)),
            Command::Unboresight(t) => format!("{}{t}", char::from(UNBORESIGHT)),
            Command::SetAlignment(t, a) => format!("A{t},{}", join(a)),
            Command::ResetAlignment(t) => format!("{}{t}", char::from(RESET_ALIGNMENT)),
            Command::PositionFilter(f) => format!("X{}", join(f)),
            Command::AttitudeFilter(f) => format!("Y{}", join(f)),
            Command::StylusMode(t, m) => format!("L{t},{m}"),
            Command::EnableStation(t, on) => {
                format!("{}{t},{}", char::from(STATION_ENABLE), u8::from(*on))
            }
            Command::QueryStations => format!("{}0", char::from(STATION_ENABLE)),
            Command::WhoAmI => char::from(WHO_AM_I).to_string(),
            Command::BitErrors => char::from(BIT_ERRORS).to_string(),
            Command::Reinitialize => char::from(REINITIALIZE).to_string(),
            Command::ResetClock => "Q".to_owned(),
        };
        let mut bytes = text.into_bytes();
        bytes.push(b'\r');
        bytes
    }

    /// Whether the unit answers this command (setters are silent unless they fail).
    pub fn expects_reply(&self) -> bool {
        matches!(
            self,
            Command::QueryFormat | Command::QueryStations | Command::WhoAmI | Command::BitErrors
        )
    }
}

/// A station number is valid (1 to 16).
pub fn station_in_range(station: u32) -> bool {
    (1..=u32::from(MAX_STATION)).contains(&station)
}

/// The error codes a Liberty puts in a record's error byte (LIBERTY.md, "Binary records").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorCode {
    /// 1.
    InvalidCommand,
    /// 2.
    StationOutOfRange,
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
    /// 8-14: an initialisation failure, with its code.
    Initialisation(u8),
    /// 15.
    Memory,
    /// 16.
    CommandTooLong,
    /// 18.
    SourceRead,
    /// 19.
    ReadOnly,
    /// Any other code.
    Other(u8),
}

impl ErrorCode {
    /// The code of an error byte.
    pub fn from_byte(code: u8) -> Self {
        match code {
            1 => ErrorCode::InvalidCommand,
            2 => ErrorCode::StationOutOfRange,
            3 => ErrorCode::InvalidParameter,
            4 => ErrorCode::TooFewParameters,
            5 => ErrorCode::TooManyParameters,
            6 => ErrorCode::ParameterBelowLimit,
            7 => ErrorCode::ParameterAboveLimit,
            8..=14 => ErrorCode::Initialisation(code),
            15 => ErrorCode::Memory,
            16 => ErrorCode::CommandTooLong,
            18 => ErrorCode::SourceRead,
            19 => ErrorCode::ReadOnly,
            other => ErrorCode::Other(other),
        }
    }

    /// The byte of the code.
    pub fn byte(self) -> u8 {
        match self {
            ErrorCode::InvalidCommand => 1,
            ErrorCode::StationOutOfRange => 2,
            ErrorCode::InvalidParameter => 3,
            ErrorCode::TooFewParameters => 4,
            ErrorCode::TooManyParameters => 5,
            ErrorCode::ParameterBelowLimit => 6,
            ErrorCode::ParameterAboveLimit => 7,
            ErrorCode::Initialisation(c) | ErrorCode::Other(c) => c,
            ErrorCode::Memory => 15,
            ErrorCode::CommandTooLong => 16,
            ErrorCode::SourceRead => 18,
            ErrorCode::ReadOnly => 19,
        }
    }

    /// A short description.
    pub fn describe(self) -> &'static str {
        match self {
            ErrorCode::InvalidCommand => "invalid command",
            ErrorCode::StationOutOfRange => "station out of range",
            ErrorCode::InvalidParameter => "invalid parameter",
            ErrorCode::TooFewParameters => "too few parameters",
            ErrorCode::TooManyParameters => "too many parameters",
            ErrorCode::ParameterBelowLimit => "parameter below limit",
            ErrorCode::ParameterAboveLimit => "parameter above limit",
            ErrorCode::Initialisation(_) => "initialisation failure",
            ErrorCode::Memory => "memory error",
            ErrorCode::CommandTooLong => "command too long",
            ErrorCode::SourceRead => "source read error",
            ErrorCode::ReadOnly => "read-only",
            ErrorCode::Other(_) => "unknown error",
        }
    }
}

impl fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "error {} ({})", self.byte(), self.describe())
    }
}

/// Whether a byte is one of the runtime error letters that mark a record suspect:
/// `a`-`g`, `A`-`G` (source axis failures), `u` (out of the compensation map), `I` (built-in test).
pub fn is_runtime_letter(byte: u8) -> bool {
    matches!(byte, b'a'..=b'g' | b'A'..=b'G' | b'u' | b'I')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_spell_as_liberty_md() {
        assert_eq!(Command::Continuous.to_bytes(), b"C\r");
        assert_eq!(Command::SetFormat(Format::Binary).to_bytes(), b"F1\r");
        assert_eq!(Command::SetUnits(Units::Centimetres).to_bytes(), b"U1\r");
        assert_eq!(Command::SetRate(Rate::Hz120).to_bytes(), b"R3\r");
        assert_eq!(
            Command::SetHemisphere(Target::One(3), [1.0, 0.0, 0.0]).to_bytes(),
            b"H3,1,0,0\r"
        );
        assert_eq!(
            Command::SetHemisphere(Target::All, [0.0, 0.0, -0.5]).to_bytes(),
            b"H*,0,0,-0.5\r"
        );
        assert_eq!(Command::QueryStations.to_bytes(), b"\x150\r");
        assert_eq!(
            Command::EnableStation(Target::One(2), false).to_bytes(),
            b"\x152,0\r"
        );
        assert_eq!(Command::Reinitialize.to_bytes(), b"\x19\r");
        assert_eq!(
            Command::PositionFilter([0.0, 1.0, 0.0, 0.0]).to_bytes(),
            b"X0,1,0,0\r"
        );
        assert_eq!(
            Command::SetOutputList(Target::One(16), OutputList::capture()).to_bytes(),
            b"O16,9,8,2,4\r"
        );
        assert_eq!(Command::Unboresight(Target::All).to_bytes(), b"\x02*\r");
    }

    #[test]
    fn item_codes_round_trip_and_sizes_match_liberty_md() {
        for code in 0..20 {
            if let Some(item) = Item::from_code(code) {
                assert_eq!(u32::from(item.code()), code);
            }
        }
        assert!(Item::from_code(13).is_none());
        assert_eq!(
            OutputList::new([Item::Position, Item::Euler]).record_len(),
            32
        );
        assert_eq!(OutputList::capture().record_len(), 40);
    }
}
