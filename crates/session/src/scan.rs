//! The CSV tokenizer under every reader: records split into fields, RFC 4180 quotes,
//! and numbers parsed without allocating.
//!
//! Reading CSV was nearly all of `phalanx model build`'s time (the `csv` crate's
//! per-record bookkeeping, UTF-8 checks per field, and `str::parse`): this splits a
//! record in one pass over its bytes, and takes the common number forms
//! (`-123.456789`) by the exact fast path of Clinger (1990): a decimal mantissa below
//! 2⁵³ and a power of ten up to 10²² are both exact in `f64`, so one division is
//! correctly rounded and gives the same bits as `str::parse`. Anything else (exponents,
//! long mantissas, `inf`) goes to `str::parse`.
//!
//! Measured against `csv-core` (the `csv` crate's tokenizer) with `fast-float2`
//! (Lemire's algorithm) behind the same reader, side by side in one run
//! (`docs/ARCHITECTURE.md` has the table and the commit to time it again): on
//! `cargo bench -p phalanx-session --bench read_long` (2 304 000 rows, 198 MB, 7 runs,
//! 2 shared cores, load 8-10) this reader's CPU mean was 721 ms, the crates' 1067 ms;
//! `csv-core` under this number parse alone 791 ms against 537 ms. The copy of every
//! byte into `csv-core`'s output, then a second pass over each field, is most of it;
//! `fast-float2` is slower than the exact case on these plain decimals too.

/// The fields of one record: byte ranges into the record's text, or into a scratch
/// copy when the record had quoted fields.
#[derive(Debug, Default)]
pub(crate) struct Fields {
    ranges: Vec<(usize, usize)>,
    scratch: Vec<u8>,
    quoted: bool,
}

impl Fields {
    /// Number of fields.
    pub fn len(&self) -> usize {
        self.ranges.len()
    }

    /// The raw bytes of field `i` (unquoted), untrimmed.
    pub fn raw<'a>(&'a self, record: &'a [u8], i: usize) -> &'a [u8] {
        let Some(&(a, b)) = self.ranges.get(i) else {
            return b"";
        };
        if self.quoted {
            &self.scratch[a..b]
        } else {
            &record[a..b]
        }
    }

    /// Field `i` of `record` (the text [`Fields::split`] was given) with ASCII
    /// whitespace trimmed.
    pub fn text<'a>(&'a self, record: &'a str, i: usize) -> &'a str {
        let Some(&(a, b)) = self.ranges.get(i) else {
            return "";
        };
        let field = if self.quoted {
            // Unquoting keeps whole characters of valid text.
            std::str::from_utf8(&self.scratch[a..b]).unwrap_or_default()
        } else {
            // Split at ASCII delimiters: always character boundaries.
            record.get(a..b).unwrap_or_default()
        };
        field.trim_ascii()
    }

    /// Splits `record` (one record, without its line end) at `delimiter`.
    ///
    /// A field that starts with `"` is quoted: `""` inside it is one quote, and the
    /// closing quote ends it (anything after it up to the delimiter is kept, as the
    /// `csv` crate does). Blanks before an opening quote are allowed.
    pub fn split(&mut self, record: &[u8], delimiter: u8) {
        self.split_known(record, delimiter, memchr::memchr(b'"', record).is_some());
    }

    /// [`Fields::split`] when the caller already knows whether `record` holds a quote.
    pub fn split_known(&mut self, record: &[u8], delimiter: u8, has_quote: bool) {
        self.ranges.clear();
        self.quoted = has_quote;
        if !self.quoted {
            let mut start = 0;
            for end in memchr::memchr_iter(delimiter, record) {
                self.ranges.push((start, end));
                start = end + 1;
            }
            self.ranges.push((start, record.len()));
            return;
        }
        self.scratch.clear();
        let mut i = 0;
        loop {
            let field_start = self.scratch.len();
            // Leading blanks, then an optional opening quote.
            let mut j = i;
            while j < record.len() && (record[j] == b' ' || record[j] == b'\t') {
                j += 1;
            }
            if j < record.len() && record[j] == b'"' {
                j += 1;
                loop {
                    match record.get(j) {
                        None => break,
                        Some(b'"') if record.get(j + 1) == Some(&b'"') => {
                            self.scratch.push(b'"');
                            j += 2;
                        }
                        Some(b'"') => {
                            j += 1;
                            break;
                        }
                        Some(&b) => {
                            self.scratch.push(b);
                            j += 1;
                        }
                    }
                }
                i = j;
            }
            while i < record.len() && record[i] != delimiter {
                self.scratch.push(record[i]);
                i += 1;
            }
            self.ranges.push((field_start, self.scratch.len()));
            if i >= record.len() {
                return;
            }
            i += 1;
        }
    }
}

impl Fields {
    /// Splits `record` at runs of blanks (spaces and tabs), ignoring blanks at its ends:
    /// for files whose columns are aligned with spaces. No quoting.
    pub fn split_blanks(&mut self, record: &[u8]) {
        self.ranges.clear();
        self.quoted = false;
        let mut i = 0;
        while i < record.len() {
            while i < record.len() && (record[i] == b' ' || record[i] == b'\t') {
                i += 1;
            }
            if i >= record.len() {
                break;
            }
            let start = i;
            while i < record.len() && record[i] != b' ' && record[i] != b'\t' {
                i += 1;
            }
            self.ranges.push((start, i));
        }
    }
}

/// Where the record starting at `from` ends: the index of the line end that closes it
/// (`\n`, `\r\n`, or a lone `\r`) and the index after that line end, or `None` when the
/// data end first. A line end inside a quoted field (as [`Fields::split`] reads quotes)
/// does not end a record.
pub(crate) fn record_end(data: &[u8], from: usize, delimiter: u8) -> Option<(usize, usize)> {
    record_end_quoted(data, from, delimiter).map(|(e, a, _)| (e, a))
}

/// [`record_end`], and whether the record holds a quote.
pub(crate) fn record_end_quoted(
    data: &[u8],
    from: usize,
    delimiter: u8,
) -> Option<(usize, usize, bool)> {
    let rest = &data[from..];
    let nl = memchr::memchr2(b'\n', b'\r', rest);
    // Common case: no quote before the line end.
    let quote = memchr::memchr(b'"', nl.map_or(rest, |nl| &rest[..nl]));
    if quote.is_none() {
        return nl.map(|nl| {
            let (e, a) = line_end_at(data, from + nl);
            (e, a, false)
        });
    }
    quoted_record_end(data, from, delimiter).map(|(e, a)| (e, a, true))
}

fn quoted_record_end(data: &[u8], from: usize, delimiter: u8) -> Option<(usize, usize)> {
    let mut i = from;
    loop {
        while matches!(data.get(i), Some(b' ' | b'\t')) {
            i += 1;
        }
        if data.get(i) == Some(&b'"') {
            i += 1;
            loop {
                match data.get(i)? {
                    b'"' if data.get(i + 1) == Some(&b'"') => i += 2,
                    b'"' => {
                        i += 1;
                        break;
                    }
                    _ => i += 1,
                }
            }
        }
        loop {
            match *data.get(i)? {
                b'\n' | b'\r' => return Some(line_end_at(data, i)),
                b if b == delimiter => {
                    i += 1;
                    break;
                }
                _ => i += 1,
            }
        }
    }
}

fn line_end_at(data: &[u8], at: usize) -> (usize, usize) {
    if data[at] == b'\r' && data.get(at + 1) == Some(&b'\n') {
        (at, at + 2)
    } else {
        (at, at + 1)
    }
}

/// Counts the line ends in `bytes` (`\n`, and `\r` not followed by `\n`).
pub(crate) fn count_lines(bytes: &[u8]) -> u64 {
    let mut n = 0;
    let mut i = 0;
    while let Some(k) = memchr::memchr2(b'\n', b'\r', &bytes[i..]) {
        let at = i + k;
        n += 1;
        i = line_end_at(bytes, at).1;
        if i >= bytes.len() {
            break;
        }
    }
    n
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The number in `text` (already trimmed): the exact fast path for plain decimals, the
/// standard library otherwise. `None` if it is not a number.
pub(crate) fn parse_number(text: &str) -> Option<f64> {
    fast_decimal(text.as_bytes()).or_else(|| text.parse::<f64>().ok())
}

/// `[+-]digits[.digits]` with at most 19 digits whose value is at most 2⁵³, and at most
/// 22 decimals: correctly rounded by one division (Clinger's fast path).
fn fast_decimal(bytes: &[u8]) -> Option<f64> {
    decimal_field(bytes, 0)
        .filter(|&(_, end)| end == bytes.len())
        .map(|(v, _)| v)
}

/// The plain decimal that starts at `record[at]` and ends at the next `,`, line end or
/// the end of `record`: its value and the index of that end. `None` when the
/// field is anything else (blanks, an exponent, too many digits: the caller then takes
/// the field's trimmed text to [`parse_number`]), so that a value returned here is the
/// one [`parse_number`] gives for the same text, bit for bit.
///
/// The form and the bound are those of [`fast_decimal`] (Clinger 1990): a mantissa of at
/// most 19 digits and at most 2⁵³ is exact in `f64`, so is 10ᵈ for `d ≤ 22`, and the
/// one division is correctly rounded.
#[inline]
pub(crate) fn decimal_field(record: &[u8], at: usize) -> Option<(f64, usize)> {
    let mut i = at;
    let negative = match record.get(i) {
        Some(b'-') => {
            i += 1;
            true
        }
        Some(b'+') => {
            i += 1;
            false
        }
        _ => false,
    };
    let int_start = i;
    // Wrapping: more than 19 digits are refused below, whatever the sum became.
    let mut mantissa = 0u64;
    while let Some(&c) = record.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(d));
        i += 1;
    }
    let mut digits = i - int_start;
    let mut decimals = 0;
    if record.get(i) == Some(&b'.') {
        i += 1;
        let frac_start = i;
        while let Some(&c) = record.get(i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(d));
            i += 1;
        }
        decimals = i - frac_start;
        digits += decimals;
    }
    if !ends_field(record.get(i)) {
        return None;
    }
    if digits == 0 || digits > 19 || decimals > 22 || mantissa > (1u64 << 53) {
        return None;
    }
    // At most 2⁵³: exact.
    #[allow(clippy::cast_precision_loss)]
    let value = mantissa as f64 / POW10[decimals];
    Some((if negative { -value } else { value }, i))
}

/// Whether `next` (the byte after a field, if any) ends the field: a `,`, a line end
/// (a record read in place in its file) or the end of the data.
#[inline]
fn ends_field(next: Option<&u8>) -> bool {
    matches!(next, None | Some(b',' | b'\n' | b'\r'))
}

/// The non-negative integer (`[+]digits`, at most 19 digits) that starts at
/// `record[at]` and ends at the next `,`, line end or the end of `record`, and the index
/// of that end; `None` for anything else (the caller then parses the trimmed text).
#[inline]
pub(crate) fn integer_field(record: &[u8], at: usize) -> Option<(u64, usize)> {
    let start = if record.get(at) == Some(&b'+') {
        at + 1
    } else {
        at
    };
    let mut i = start;
    let mut value = 0u64;
    while let Some(&c) = record.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        value = value.wrapping_mul(10).wrapping_add(u64::from(d));
        i += 1;
    }
    let digits = i - start;
    if digits == 0 || digits > 19 || !ends_field(record.get(i)) {
        return None;
    }
    Some((value, i))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn splits_plain_and_quoted_fields() {
        let mut f = Fields::default();
        let rec = b"a, b ,,\"c,\"\"d\"\"\",e";
        f.split(rec, b',');
        let got: Vec<&str> = (0..f.len())
            .map(|i| f.text(std::str::from_utf8(rec).unwrap(), i))
            .collect();
        assert_eq!(got, ["a", "b", "", "c,\"d\"", "e"]);
        let rec = b"1;2;";
        f.split(rec, b';');
        assert_eq!(f.len(), 3);
        assert_eq!(f.text("1;2;", 2), "");
    }

    #[test]
    fn records_end_at_line_ends_outside_quotes() {
        let data = b"a,\"x\ny\",b\r\nnext";
        assert_eq!(record_end(data, 0, b','), Some((9, 11)));
        assert_eq!(record_end(data, 11, b','), None);
        assert_eq!(record_end(b"a\rb", 0, b','), Some((1, 2)));
        assert_eq!(count_lines(b"a\r\nb\nc\rd"), 3);
    }

    #[test]
    fn numbers_parse_like_the_standard_library() {
        for text in [
            "0",
            "-0.0",
            "1.5",
            "251.3012",
            "-12.071100",
            "179.999999",
            "1e5",
            ".5",
            "5.",
            "+3.25",
            "12345678901234567890.5",
            "0.0000000000000000000000001",
        ] {
            let ours = parse_number(text).unwrap();
            let std = text.parse::<f64>().unwrap();
            assert_eq!(ours.to_bits(), std.to_bits(), "{text}");
        }
        for text in ["", "-", ".", "1.2.3", "abc", "1,5"] {
            assert!(parse_number(text).is_none(), "{text}");
        }
        assert!(parse_number("NaN").unwrap().is_nan());
    }

    #[test]
    fn fields_parse_like_their_trimmed_text() {
        let rec = b"12.5,-0.000001,+3,1e5, 4,5.,.5,abc,,99999999999999999999,9007199254740993";
        let mut f = Fields::default();
        f.split(rec, b',');
        let text = std::str::from_utf8(rec).unwrap();
        let mut at = 0;
        for i in 0..f.len() {
            let field = f.text(text, i);
            let ours = decimal_field(rec, at);
            if let Some((v, end)) = ours {
                assert_eq!(
                    Some(v.to_bits()),
                    parse_number(field).map(f64::to_bits),
                    "{field}"
                );
                assert!(end == rec.len() || rec[end] == b',');
            }
            at += f.raw(rec, i).len() + 1;
        }
        assert_eq!(decimal_field(rec, 0), Some((12.5, 4)));
        assert_eq!(decimal_field(rec, 18), None); // 1e5: the standard library's
        assert_eq!(decimal_field(rec, 22), None); // a blank
        assert_eq!(integer_field(b"+42,x", 0), Some((42, 3)));
        assert_eq!(integer_field(b"42x", 0), None);
        assert_eq!(integer_field(b",", 0), None);
    }

    proptest! {
        #[test]
        fn fields_match_parse_number(text in "[-+]?[0-9]{0,21}(\\.[0-9]{0,24})?") {
            let rec = format!("{text},1");
            let ours = decimal_field(rec.as_bytes(), 0);
            if let Some((v, end)) = ours {
                prop_assert_eq!(end, text.len());
                prop_assert_eq!(Some(v.to_bits()), parse_number(&text).map(f64::to_bits));
            }
            // Up to 15 digits is always below 2⁵³: always the fast path.
            let digits = text.bytes().filter(u8::is_ascii_digit).count();
            if (1..=15).contains(&digits) {
                prop_assert!(ours.is_some(), "{}", text);
            }
        }

        #[test]
        fn fixed_point_numbers_are_exact(v in -1.0e6..1.0e6f64, decimals in 0usize..10) {
            let text = format!("{v:.decimals$}");
            let ours = parse_number(&text).unwrap();
            prop_assert_eq!(ours.to_bits(), text.parse::<f64>().unwrap().to_bits());
        }

        #[test]
        fn any_float_text_is_exact(v in any::<f64>().prop_filter("finite", |v| v.is_finite())) {
            let text = format!("{v}");
            let ours = parse_number(&text).unwrap();
            prop_assert_eq!(ours.to_bits(), v.to_bits());
        }
    }
}
