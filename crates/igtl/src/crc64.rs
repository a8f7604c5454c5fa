//! The 64-bit CRC of an OpenIGTLink message body: ECMA-182's polynomial
//! `0x42F0E1EBA9EA3693`, most significant bit first, initial value 0, no final XOR
//! (the protocol's header page; `crc64` in the reference library's `igtl_util.c`,
//! called with an initial CRC of 0 by every `igtl_*_get_crc`).
//!
//! ```
//! // The catalogue's check value of CRC-64/ECMA-182: the CRC of "123456789".
//! assert_eq!(phalanx_igtl::crc64::crc64(b"123456789"), 0x6C40_DF5F_0B49_7347);
//! ```

/// ECMA-182's generator polynomial (the x⁶⁴ term implicit).
pub const POLYNOMIAL: u64 = 0x42F0_E1EB_A9EA_3693;

/// The byte-wise table, as the reference library's: `TABLE[i]` is the CRC register
/// after feeding the byte `i` into a zero register.
pub const TABLE: [u64; 256] = table();

const fn table() -> [u64; 256] {
    let mut t = [0u64; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = (i as u64) << 56;
        let mut bit = 0;
        while bit < 8 {
            c = if c & (1 << 63) != 0 {
                (c << 1) ^ POLYNOMIAL
            } else {
                c << 1
            };
            bit += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

/// Feeds `data` into a CRC register (`igtl_util.c`'s `crc64(data, len, crc)`).
pub fn update(mut crc: u64, data: &[u8]) -> u64 {
    for &b in data {
        // The index is the top byte of the register XOR the data byte.
        #[allow(clippy::cast_possible_truncation)]
        let top = (crc >> 56) as u8;
        crc = TABLE[usize::from(b ^ top)] ^ (crc << 8);
    }
    crc
}

/// The CRC of a whole body.
pub fn crc64(data: &[u8]) -> u64 {
    update(0, data)
}
