//! Compact, lossless encoding of arrays of samples for the input records.
//!
//! A channel is written in one of two forms, chosen per array:
//!
//! - **decimal**: when every value is exactly an integer count of 10^-k
//!   (k from 0 to 9: what a SCADA export or a CSV of fixed decimals gives),
//!   the counts as zigzag varint deltas from one sample to the next. A
//!   beam angle of 0.001 deg resolution costs about two bytes a sample.
//! - **raw**: otherwise (full-precision floats, such as a simulated cycle),
//!   the IEEE 754 binary64 values, little-endian, 8 bytes a sample.
//!
//! The decimal form is chosen only after every value has been decoded back
//! bit for bit (the same division as [`decode_f64s`] makes), so no accepted
//! value can change; -0.0, for one, goes raw.
//!
//! Every read is bounds-checked: a truncated or foreign array is an error,
//! never a panic.

/// The form of an array of f64 (the byte after its length).
const RAW: u8 = 0;
const DECIMAL: u8 = 1;
/// The most decimals the decimal form tries.
const MAX_DECIMALS: u8 = 9;
/// Counts beyond 2^53 are not all exact in an f64.
const MAX_COUNT: f64 = 9_007_199_254_740_992.0;

/// Why stored bytes cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("samples: {0}")]
pub struct DecodeError(pub String);

fn err(what: impl Into<String>) -> DecodeError {
    DecodeError(what.into())
}

fn scale(decimals: u8) -> f64 {
    10f64.powi(i32::from(decimals))
}

/// The counts of `values` at `decimals` decimals, if every value is one
/// exactly.
fn counts(values: &[f64], decimals: u8) -> Option<Vec<i64>> {
    let s = scale(decimals);
    values
        .iter()
        .map(|&v| {
            let n = (v * s).round();
            if n.abs() >= MAX_COUNT {
                return None;
            }
            // Checked on the integer, as decoding will see it: -0.0 becomes
            // 0 and fails here.
            let n = n as i64;
            ((n as f64 / s).to_bits() == v.to_bits()).then_some(n)
        })
        .collect()
}

fn zigzag(n: i64) -> u64 {
    ((n << 1) ^ (n >> 63)) as u64
}

fn unzigzag(z: u64) -> i64 {
    ((z >> 1) as i64) ^ -((z & 1) as i64)
}

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A cursor over stored bytes.
pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// Reads `bytes` from the start.
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, at: 0 }
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        let end = self.at.checked_add(n).filter(|e| *e <= self.bytes.len());
        let end = end.ok_or_else(|| err(format!("truncated at byte {}", self.at)))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    /// One byte.
    pub fn byte(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }

    /// A little-endian u32.
    pub fn u32(&mut self) -> Result<u32, DecodeError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn varint(&mut self) -> Result<u64, DecodeError> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = self.byte()?;
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(err("a varint longer than 64 bits"))
    }

    /// Whether every byte was read.
    pub fn is_done(&self) -> bool {
        self.at == self.bytes.len()
    }
}

/// Appends `values`: their number (u32), the form, and the samples.
pub fn encode_f64s(out: &mut Vec<u8>, values: &[f64]) {
    out.extend_from_slice(&(values.len() as u32).to_le_bytes());
    let decimal = (0..=MAX_DECIMALS).find_map(|k| counts(values, k).map(|c| (k, c)));
    match decimal {
        Some((k, counts)) => {
            out.push(DECIMAL);
            out.push(k);
            let mut previous = 0i64;
            for n in counts {
                // Both below 2^53 in magnitude: the difference cannot overflow.
                put_varint(out, zigzag(n - previous));
                previous = n;
            }
        }
        None => {
            out.push(RAW);
            for v in values {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// Reads an array written by [`encode_f64s`].
pub fn decode_f64s(r: &mut Reader<'_>) -> Result<Vec<f64>, DecodeError> {
    let n = r.u32()? as usize;
    match r.byte()? {
        RAW => {
            let bytes = r.take(n.checked_mul(8).ok_or_else(|| err("length overflows"))?)?;
            Ok(bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect())
        }
        DECIMAL => {
            let k = r.byte()?;
            if k > MAX_DECIMALS {
                return Err(err(format!("{k} decimals")));
            }
            let s = scale(k);
            // At least one byte a sample: a length beyond the bytes left
            // never allocates more than they could hold.
            let mut out = Vec::with_capacity(n.min(r.bytes.len() - r.at));
            let mut count = 0i64;
            for _ in 0..n {
                count = count
                    .checked_add(unzigzag(r.varint()?))
                    .filter(|c| (*c as f64).abs() < MAX_COUNT)
                    .ok_or_else(|| err("a count beyond 2^53"))?;
                out.push(count as f64 / s);
            }
            Ok(out)
        }
        form => Err(err(format!("unknown form {form}"))),
    }
}

/// Appends `flags`: their number (u32) and one bit each, first in the
/// lowest bit.
pub fn encode_bools(out: &mut Vec<u8>, flags: &[bool]) {
    out.extend_from_slice(&(flags.len() as u32).to_le_bytes());
    for chunk in flags.chunks(8) {
        out.push(
            chunk
                .iter()
                .enumerate()
                .fold(0u8, |b, (i, f)| b | (u8::from(*f) << i)),
        );
    }
}

/// Reads flags written by [`encode_bools`].
pub fn decode_bools(r: &mut Reader<'_>) -> Result<Vec<bool>, DecodeError> {
    let n = r.u32()? as usize;
    let bytes = r.take(n.div_ceil(8))?;
    Ok((0..n).map(|i| bytes[i / 8] & (1 << (i % 8)) != 0).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(values: &[f64]) -> (Vec<u8>, Vec<f64>) {
        let mut out = Vec::new();
        encode_f64s(&mut out, values);
        let mut r = Reader::new(&out);
        let back = decode_f64s(&mut r).unwrap();
        assert!(r.is_done());
        (out, back)
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn values_of_a_few_decimals_take_about_two_bytes_and_come_back_bit_for_bit() {
        let values: Vec<f64> = (0..511)
            .map(|i| ((f64::from(i) * 0.0123).sin() * 25_000.0).round() / 1000.0)
            .collect();
        let (bytes, back) = round_trip(&values);
        assert_eq!(bits(&back), bits(&values));
        assert_eq!(bytes[4], DECIMAL);
        assert!(bytes.len() < 3 * values.len(), "{} bytes", bytes.len());
    }

    #[test]
    fn full_precision_values_and_awkward_ones_are_kept_raw_bit_for_bit() {
        let awkward = [
            0.1 + 0.2,
            -0.0,
            1e300,
            f64::MIN_POSITIVE,
            2.0f64.powi(60),
            -359.999_999_999_9,
        ];
        for v in awkward {
            let (_, back) = round_trip(&[1.5, v, 2.25]);
            assert_eq!(bits(&back), bits(&[1.5, v, 2.25]), "{v:e}");
        }
        let (bytes, _) = round_trip(&[0.1 + 0.2]);
        assert_eq!(bytes[4], RAW);
        let (bytes, back) = round_trip(&[]);
        assert!(back.is_empty());
        assert_eq!(bytes.len(), 6, "length, form and the decimals");
    }

    #[test]
    fn integers_and_tenths_pick_the_fewest_decimals() {
        let (bytes, _) = round_trip(&[0.0, 360.0, -12.0]);
        assert_eq!(&bytes[4..6], &[DECIMAL, 0]);
        let (bytes, back) = round_trip(&[0.1, 0.2, 0.30000000000000004]);
        assert_eq!(bytes[4], RAW, "0.1 + 0.2 is not 0.3");
        assert_eq!(back[2], 0.1 + 0.2);
        let (bytes, _) = round_trip(&[0.1, 0.2, 0.3]);
        assert_eq!(&bytes[4..6], &[DECIMAL, 1]);
    }

    #[test]
    fn flags_round_trip_eight_to_a_byte() {
        let flags: Vec<bool> = (0..19).map(|i| i % 3 == 0).collect();
        let mut out = Vec::new();
        encode_bools(&mut out, &flags);
        assert_eq!(out.len(), 4 + 3);
        assert_eq!(decode_bools(&mut Reader::new(&out)).unwrap(), flags);
    }

    #[test]
    fn truncated_or_foreign_bytes_are_errors_not_panics() {
        let mut out = Vec::new();
        encode_f64s(&mut out, &[1.25, 2.5, 1e-300]);
        for cut in 0..out.len() {
            assert!(
                decode_f64s(&mut Reader::new(&out[..cut])).is_err(),
                "cut at {cut}"
            );
        }
        let huge = [0xff, 0xff, 0xff, 0xff, DECIMAL, 2, 1];
        assert!(decode_f64s(&mut Reader::new(&huge)).is_err());
        let raw = [0xff, 0xff, 0xff, 0xff, RAW];
        assert!(decode_f64s(&mut Reader::new(&raw)).is_err());
        assert!(decode_f64s(&mut Reader::new(&[1, 0, 0, 0, 7])).is_err());
        assert!(decode_bools(&mut Reader::new(&[9, 0, 0, 0, 1])).is_err());
    }
}
