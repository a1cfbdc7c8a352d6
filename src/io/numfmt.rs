//! Decimal text of `f64` values for the result files (`trajectory.csv`, `.sto`, `.mot`),
//! several times faster than the standard library's formatting.
//!
//! A run of 5 000 records writes about 300 000 numbers; the standard library's fixed-precision
//! formatting (`{:.9e}`, exact Grisu with a Dragon4 fallback) cost more than the simulation
//! itself. Here the shortest decimal digits that read back to the same value come from
//! [Ryū](https://crates.io/crates/ryu) (Adams, *Ryū: fast float-to-string conversion*,
//! PLDI 2018) and, in [`push_display`]'s plain notation (`[1e-5, 1e16)`, every `.sto`/`.mot`
//! value of a run), from [Żmij](https://crates.io/crates/zmij) (Zverovich's Schubfach-based
//! algorithm, about half of Ryū's instructions), whose text there is Ryū's byte for byte:
//! both write the shortest digits, the closer of two, the even one at an exact tie
//! (`plain_notation_is_ryus_text` checks 3 million values):
//!
//! * [`push_display`] and [`push_lower_exp`] write those digits as `{}` and `{:e}` lay them
//!   out. Both are the shortest decimals that read back to `x`; where two such decimals are
//!   equally close to `x` (an exact tie, e.g. `2146982844103310.25`), Ryū keeps the even
//!   last digit and the standard library rounds up. Either reads back to `x`.
//! * [`push_sci`] (`{:.Ne}`, up to ten significant digits) and [`push_fixed`] (`{:.N}`, up
//!   to six places) write exactly what the standard library writes. They append bytes (the
//!   rows of `trajectory.csv` are written as bytes): a `String` would check each number's
//!   ASCII for UTF-8 again, which was a quarter of their cost. With `k` digits wanted
//!   (`k = 10` for `{:.9e}`), one multiplication or division by an exact power of ten gives
//!   `y = |x|·10^(k−1−e) ∈ [10^(k−1), 10^k)`, correctly rounded and so within 1.1e-6 of the
//!   exact value: rounding `y` to an integer is exact unless `y` lies within 1e-4 of a
//!   midpoint. Otherwise (and for exponents beyond the table of exact powers, 10²²) the `k`
//!   digits are rounded from the shortest digits `D` (`n` of them): rounding moves across a
//!   midpoint `M = d₁…d_k5` only if `M` lies between `x` and `D`, i.e. inside the interval
//!   of decimals that read back to `x`. `M` has `k + 1` digits, so that needs `n ≥ k + 1`;
//!   for `n > k + 1` `M` would be a shorter string in the interval, and for `n = k + 1` the
//!   closer of two shortest strings (Ryū returns the closest), unless `D = M` itself. For a
//!   normal `x` (53-bit mantissa, ~16 digits) the interval is also far narrower than a unit
//!   of the 10th digit, so `D` padded with zeros is exact when `n ≤ k`. The remaining cases
//!   (`D` with `k + 1` digits ending in 5, subnormal `x`) use the standard library.
//!
//! tests/suite/numfmt.rs compares every form with the standard library on about two million
//! values.

use std::fmt::Write as _;
use std::io::Write as _;

/// The shortest decimal digits of a finite `x`: `x = ±d₁.d₂…dₙ × 10^exp`.
struct Shortest {
    negative: bool,
    /// ASCII digits `d₁ … dₙ` (no leading or trailing zeros; `n = 0` for zero).
    digits: [u8; 24],
    n: usize,
    /// Decimal exponent of `d₁`.
    exp: i32,
}

impl Shortest {
    /// Split Ryū's text of `x` (`-1.25e-7`, `0.003`, `1e16`, `-0.0`) into digits and exponent.
    fn of(x: f64) -> Shortest {
        let mut buf = ryu::Buffer::new();
        Self::parse(buf.format_finite(x).as_bytes())
    }

    fn parse(text: &[u8]) -> Shortest {
        // One pass: the sign, the digits without leading zeros, the number of places before
        // the point, and the exponent after `e`.
        let mut digits = [b'0'; 24];
        let (mut negative, mut n, mut int_len, mut before_point) = (false, 0usize, 0i32, true);
        let mut k = 0;
        while k < text.len() {
            let c = text[k];
            k += 1;
            match c {
                b'-' => negative = true,
                b'.' => before_point = false,
                b'e' => break,
                _ => {
                    int_len += i32::from(before_point);
                    if n == 0 && c == b'0' {
                        int_len -= 1;
                    } else if n < digits.len() {
                        digits[n] = c;
                        n += 1;
                    }
                }
            }
        }
        let exp_part = parse_exponent(&text[k..]);
        while n > 0 && digits[n - 1] == b'0' {
            n -= 1;
        }
        Shortest { negative, digits, n, exp: int_len + exp_part - 1 }
    }
}

fn parse_exponent(t: &[u8]) -> i32 {
    let (sign, t) = match t.split_first() {
        Some((b'-', rest)) => (-1, rest),
        _ => (1, t),
    };
    sign * t.iter().fold(0i32, |a, &c| a * 10 + i32::from(c.wrapping_sub(b'0')))
}

fn push_digits(s: &mut String, d: &[u8]) {
    // Ryū writes ASCII digits only.
    s.push_str(std::str::from_utf8(d).unwrap_or_default());
}

fn push_exponent(s: &mut String, e: i32) {
    s.push('e');
    if e < 0 {
        s.push('-');
    }
    let mut buf = [b'0'; 20];
    push_digits(s, decimal_digits(u64::from(e.unsigned_abs()), &mut buf));
}

/// "00" … "99": two digits per division.
const PAIRS: &[u8; 200] = b"00010203040506070809101112131415161718192021222324252627282930313233343536373839\
404142434445464748495051525354555657585960616263646566676869707172737475767778798081828384858687888990919293949596979899";

/// `v`'s last `out.len()` decimal digits into `out`, zero-padded on the left.
fn write_digits(mut v: u64, out: &mut [u8]) {
    let mut k = out.len();
    while k >= 2 {
        let p = (v % 100) as usize * 2;
        v /= 100;
        out[k - 2] = PAIRS[p];
        out[k - 1] = PAIRS[p + 1];
        k -= 2;
    }
    if k == 1 {
        out[0] = b'0' + (v % 10) as u8;
    }
}

/// The decimal digits of `v` (no leading zeros; `0` for zero), written into the end of `buf`.
fn decimal_digits(mut v: u64, buf: &mut [u8; 20]) -> &[u8] {
    let mut k = buf.len();
    loop {
        k -= 1;
        buf[k] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    &buf[k..]
}

/// `x` for a message: Rust's `{}` (shortest digits) for ordinary sizes, `{:e}` below 1e-5 and
/// from 1e16 on (a subnormal or a huge value is not printed with hundreds of digits).
pub(crate) fn readable(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Append `x` as Rust's `{}` writes it (shortest digits, plain decimal notation).
pub(crate) fn push_display(s: &mut String, x: f64) {
    if !x.is_finite() {
        let _ = write!(s, "{x}");
        return;
    }
    if (1e-5..1e16).contains(&x.abs()) {
        // Żmij's own plain notation here (`1234.5`, `0.00012`; the same text as Ryū's, see
        // the module docs), but `1234.0` is `1234`.
        let mut buf = zmij::Buffer::new();
        let text = buf.format_finite(x);
        push_short(s, text.strip_suffix(".0").unwrap_or(text));
        return;
    }
    let mut buf = ryu::Buffer::new();
    let d = Shortest::parse(buf.format_finite(x).as_bytes());
    if d.negative {
        s.push('-');
    }
    if d.n == 0 {
        s.push('0');
        return;
    }
    let digits = &d.digits[..d.n];
    if d.exp >= 0 {
        let int_len = d.exp as usize + 1;
        if d.n <= int_len {
            push_digits(s, digits);
            s.extend(std::iter::repeat_n('0', int_len - d.n));
        } else {
            push_digits(s, &digits[..int_len]);
            s.push('.');
            push_digits(s, &digits[int_len..]);
        }
    } else {
        s.push_str("0.");
        s.extend(std::iter::repeat_n('0', (-d.exp - 1) as usize));
        push_digits(s, digits);
    }
}

/// Append `text` to `s` with copies of fixed size (a few register moves: no call to `memcpy`
/// for a length known only at run time, which costs as much as formatting a number) when it
/// is 8 to 24 bytes long, as a number's text is.
#[inline(always)]
fn push_short(s: &mut String, text: &str) {
    let b = text.as_bytes();
    let n = b.len();
    if !(8..=24).contains(&n) {
        s.push_str(text);
        return;
    }
    // The first 8 (or 16) bytes and the last 8, overlapping where the text is shorter.
    let mut out = [b'0'; 24];
    out[..8].copy_from_slice(&b[..8]);
    if n > 16 {
        out[8..16].copy_from_slice(&b[8..16]);
    }
    out[n - 8..n].copy_from_slice(&b[n - 8..]);
    // SAFETY: the first `n` bytes of `out` are those of `text`, which is valid UTF-8; the
    // rest (ASCII zeros) is cut off again, so the string stays valid UTF-8.
    push_prefix(unsafe { s.as_mut_vec() }, &out, n);
}

/// Append `x` as Rust's `{:e}` writes it (shortest digits, `d.ddde-7`).
pub(crate) fn push_lower_exp(s: &mut String, x: f64) {
    if !x.is_finite() {
        let _ = write!(s, "{x:e}");
        return;
    }
    let d = Shortest::of(x);
    if d.negative {
        s.push('-');
    }
    if d.n == 0 {
        s.push_str("0e0");
        return;
    }
    push_digits(s, &d.digits[..1]);
    if d.n > 1 {
        s.push('.');
        push_digits(s, &d.digits[1..d.n]);
    }
    push_exponent(s, d.exp);
}

/// Most significant digits [`push_sci`] rounds itself (more go to the standard library).
pub(crate) const MAX_SCI_DIGITS: usize = 10;

/// Exact powers of ten `10⁰ … 10²²` (every one is an `f64`).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// How close (in units of the last digit) a scaled value may come to a rounding midpoint
/// before the scaled path gives up: the scaling is one correctly rounded operation, so a
/// scaled value below `10¹⁰` is within `10¹⁰ · 2⁻⁵³ ≈ 1.1e-6` of the exact one.
const MIDPOINT_MARGIN: f64 = 1e-4;

/// Exact powers of ten `10⁰ … 10¹⁰` as integers.
const POW10_INT: [u64; 11] =
    [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000, 1_000_000_000, 10_000_000_000];

/// `(d, e)` with `|x| ≈ d · 10^(e+1−k)`, `d` the `k` digits `{:.(k−1)e}` writes, from one
/// exact scaling by a power of ten; `None` when the decimal exponent is out of the table's
/// reach or the scaled value lies too near a rounding midpoint to decide.
fn sci_scaled(a: f64, k: usize) -> Option<(u64, i32)> {
    let (lo, hi) = (POW10[k - 1], POW10[k]);
    // Decimal exponent from the binary one, ⌊b · log₁₀ 2⌋ as `b · 78913 / 2¹⁸` (an arithmetic
    // shift floors; no libm call), corrected below.
    let b = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    let mut e = (b * 78913) >> 18;
    for _ in 0..3 {
        let shift = k as i32 - 1 - e;
        let y = match shift {
            0..=22 => a * POW10[shift as usize],
            -22..=-1 => a / POW10[(-shift) as usize],
            _ => return None,
        };
        if y < lo {
            e -= 1;
            continue;
        }
        if y >= hi {
            e += 1;
            continue;
        }
        // y is positive and below 10¹⁰: truncation is its floor (and no libm call).
        let int = y as u64;
        let frac = y - int as f64;
        if (frac - 0.5).abs() < MIDPOINT_MARGIN {
            return None;
        }
        let d = int + u64::from(frac > 0.5);
        return Some(if d == POW10_INT[k] { (POW10_INT[k - 1], e + 1) } else { (d, e) });
    }
    None
}

/// The ten decimal digits of `v < 10¹⁰`, zero-padded on the left: one division of the
/// 64-bit value, then two digits at a time from 32-bit parts whose divisions do not wait for
/// each other (what [`write_digits`] writes into ten bytes, in fewer steps).
#[inline(always)]
fn ten_digits(v: u64) -> [u8; 10] {
    let hi = (v / 100_000_000) as usize % 100;
    let lo = (v % 100_000_000) as u32;
    let (a, b) = (lo / 10_000, lo % 10_000);
    let mut out = [b'0'; 10];
    for (i, p) in
        [hi, (a / 100) as usize, (a % 100) as usize, (b / 100) as usize, (b % 100) as usize].into_iter().enumerate()
    {
        out[2 * i] = PAIRS[2 * p];
        out[2 * i + 1] = PAIRS[2 * p + 1];
    }
    out
}

/// Append `x` with `digits` significant digits as Rust's `{:.(digits−1)e}` writes it
/// (`push_sci(s, x, 10)` is `{:.9e}`: `d.ddddddddde-7`), as ASCII bytes.
pub(crate) fn push_sci(s: &mut Vec<u8>, x: f64, digits: usize) {
    let k = digits;
    if x.is_nan() {
        // As the standard library writes it, whatever the precision (`so_distance` of the
        // records nobody asked it for).
        s.extend_from_slice(b"NaN");
        return;
    }
    if !(1..=MAX_SCI_DIGITS).contains(&k) || !x.is_finite() || (x != 0.0 && x.abs() < f64::MIN_POSITIVE) {
        // Subnormal values: too few bits for the digit arguments of the module docs.
        let _ = write!(s, "{x:.*e}", k.saturating_sub(1));
        return;
    }
    // The text is laid out in `out` from index 1 (a minus sign goes at index 0): the `k`
    // digits are written at 2..2 + k, then the first one moves in front of the point.
    // `-d.ddddddddde-308` fits in 17 bytes.
    let mut out = [b'0'; 24];
    let exp = match if x == 0.0 { Some((0, 0)) } else { sci_scaled(x.abs(), k) } {
        Some((d, e)) => {
            if k == MAX_SCI_DIGITS {
                out[2..2 + MAX_SCI_DIGITS].copy_from_slice(&ten_digits(d));
            } else {
                write_digits(d, &mut out[2..2 + k]);
            }
            e
        }
        None => {
            let mut digits = [b'0'; MAX_SCI_DIGITS];
            match sci_from_shortest(x, k, &mut digits) {
                Some(e) => {
                    out[2..2 + k].copy_from_slice(&digits[..k]);
                    e
                }
                None => {
                    let _ = write!(s, "{x:.*e}", k - 1);
                    return;
                }
            }
        }
    };
    out[1] = out[2];
    let mut len = if k > 1 {
        out[2] = b'.';
        2 + k
    } else {
        2
    };
    out[len] = b'e';
    len += 1;
    out[len] = b'-';
    len += usize::from(exp < 0);
    let e = exp.unsigned_abs() as usize;
    if e >= 100 {
        out[len] = b'0' + (e / 100) as u8;
        len += 1;
    }
    if e >= 10 {
        let p = 2 * (e % 100);
        out[len] = PAIRS[p];
        out[len + 1] = PAIRS[p + 1];
        len += 2;
    } else {
        out[len] = b'0' + e as u8;
        len += 1;
    }
    out[0] = b'-';
    let start = usize::from(!x.is_sign_negative());
    // A copy of fixed size from `start` (a few register moves), the surplus cut off again.
    let end = s.len() + len - start;
    s.extend_from_slice(&out[start..start + 23]);
    s.truncate(end);
}

/// Append the first `len` bytes of `out`: the whole fixed-size array is copied (a few
/// register moves, no call to `memcpy` for a length known only at run time) and the
/// surplus cut off again.
#[inline(always)]
fn push_prefix(s: &mut Vec<u8>, out: &[u8; 24], len: usize) {
    let end = s.len() + len;
    s.extend_from_slice(out);
    s.truncate(end);
}

/// The `k` digits of `{:.(k−1)e}` rounded from Ryū's shortest digits (see the module docs)
/// into `out`, and the exponent; `None` when the shortest digits are the midpoint itself.
fn sci_from_shortest(x: f64, k: usize, out: &mut [u8; MAX_SCI_DIGITS]) -> Option<i32> {
    let mut buf = ryu::Buffer::new();
    let d = Shortest::parse(buf.format_finite(x).as_bytes());
    if d.n == k + 1 && d.digits[k] == b'5' {
        return None;
    }
    let keep = d.n.min(k);
    out[..keep].copy_from_slice(&d.digits[..keep]);
    out[keep..].fill(b'0');
    let mut exp = d.exp;
    if d.n > k && d.digits[k] >= b'5' {
        // Round up, carrying; 9.99|5… becomes 1.00 × 10^(exp + 1).
        let mut i = k;
        loop {
            if i == 0 {
                out[0] = b'1';
                exp += 1;
                break;
            }
            i -= 1;
            if out[i] == b'9' {
                out[i] = b'0';
            } else {
                out[i] += 1;
                break;
            }
        }
    }
    Some(exp)
}

/// Most decimal places [`push_fixed`] rounds itself.
pub(crate) const MAX_FIXED_PLACES: usize = 6;

/// Append `x` with `places` decimal places as Rust's `{:.places$}` writes it, as ASCII
/// bytes. While `y = |x|·10^places < 10¹⁰`, `y` comes from one correctly rounded
/// multiplication, within 1.1e-6 of the exact product, and is rounded as in [`push_sci`];
/// larger values, more places and near-midpoints use the standard library.
pub(crate) fn push_fixed(s: &mut Vec<u8>, x: f64, places: usize) {
    let y = x.abs() * POW10[places.min(MAX_FIXED_PLACES)];
    if places > MAX_FIXED_PLACES || y.is_nan() || y >= 1e10 {
        let _ = write!(s, "{x:.places$}");
        return;
    }
    // y is non-negative and below 10¹⁰: truncation is its floor.
    let int_part = y as u64;
    let frac = y - int_part as f64;
    if (frac - 0.5).abs() < MIDPOINT_MARGIN {
        let _ = write!(s, "{x:.places$}");
        return;
    }
    let v = int_part + u64::from(frac > 0.5);
    let scale = POW10[places] as u64;
    let (int, fr) = (v / scale, v % scale);
    // `-9999999999.999999` fits in 18 bytes.
    let mut out = [b'0'; 24];
    let mut len = 0;
    if x.is_sign_negative() {
        out[0] = b'-';
        len = 1;
    }
    let mut buf = [b'0'; 20];
    for &c in decimal_digits(int, &mut buf) {
        out[len] = c;
        len += 1;
    }
    if places > 0 {
        out[len] = b'.';
        len += 1;
        write_digits(fr, &mut out[len..len + places]);
        len += places;
    }
    push_prefix(s, &out, len);
}

/// These writers write exactly what Rust's `{:.Ne}` and `{:.N}` write, and the same shortest digits
/// as `{}` and `{:e}` (at an exact tie between two shortest decimals Ryū keeps the even
/// digit, the standard library rounds up: both read back to the value).
#[cfg(test)]
mod tests {
    use super::{push_display, push_fixed, push_lower_exp, push_sci};
    use crate::math::SplitMix64;

    /// `ours` is `std`, or (an exact tie) as long, reading back to `x`, with an even last digit
    /// where `std`'s is odd.
    fn same_shortest(ours: &str, std: &str, x: f64, what: &str) -> bool {
        if ours == std {
            return true;
        }
        let last = |s: &str| s.split('e').next().and_then(|m| m.bytes().last()).map(|c| c - b'0');
        let tie = ours.len() == std.len()
            && ours.parse::<f64>().is_ok_and(|y| y.to_bits() == x.to_bits())
            && last(ours).is_some_and(|d| d % 2 == 0)
            && last(std).is_some_and(|d| d % 2 == 1);
        assert!(tie, "{what} of {x:e} ({:#x}): {ours} against {std}", x.to_bits());
        false
    }

    /// Checks `x`; returns the number of exact ties met (0..=2).
    fn check(x: f64) -> usize {
        let mut b: Vec<u8> = Vec::new();
        for digits in [1, 4, 7, 10, 12] {
            b.clear();
            push_sci(&mut b, x, digits);
            let text = String::from_utf8_lossy(&b);
            assert_eq!(text, format!("{x:.*e}", digits - 1), "{{:.{}e}} of {x:e} ({:#x})", digits - 1, x.to_bits());
        }
        if x.abs() < 1e12 || !x.is_finite() {
            // Fixed notation of huge values has hundreds of digits; the writer uses it for time,
            // angles in degrees and solve times.
            for places in [0, 2, 6, 8] {
                b.clear();
                push_fixed(&mut b, x, places);
                let text = String::from_utf8_lossy(&b);
                assert_eq!(text, format!("{x:.places$}"), "{{:.{places}}} of {x:e} ({:#x})", x.to_bits());
            }
        }
        let mut s = String::new();
        push_lower_exp(&mut s, x);
        let mut ties = usize::from(!same_shortest(&s, &format!("{x:e}"), x, "{:e}"));
        // Plain decimal notation of huge or tiny values has hundreds of digits: the writers use
        // it within [1e-6, 1e15) only, test it a little wider.
        if x == 0.0 || (1e-9..1e18).contains(&x.abs()) {
            s.clear();
            push_display(&mut s, x);
            ties += usize::from(!same_shortest(&s, &format!("{x}"), x, "{}"));
        }
        ties
    }

    #[test]
    fn every_form_matches_the_standard_library_on_random_values() {
        let mut rng = SplitMix64::new(2026);
        let mut ties = 0;
        for _ in 0..400_000 {
            // Any bit pattern (every exponent, subnormals, NaN and infinities included).
            ties += check(f64::from_bits(rng.next_u64()));
        }
        for _ in 0..400_000 {
            // Values of the size results have, with every mantissa.
            let e = (rng.next_u64() % 40) as i32 - 20;
            let m = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            let sign = if rng.next_u64() & 1 == 0 { 1.0 } else { -1.0 };
            ties += check(sign * (1.0 + m) * 10f64.powi(e));
        }
        for _ in 0..200_000 {
            // Short decimals (few shortest digits) and the rounding midpoints of `{:.9e}`:
            // 10 or 11 significant digits ending in 5, and carries through 9s.
            let d = rng.next_u64() % 100_000_000_000;
            let e = (rng.next_u64() % 30) as i32 - 15;
            ties += check(d as f64 * 10f64.powi(e));
            ties += check((d * 10 + 5) as f64 * 10f64.powi(e - 1));
            ties += check((9_999_999_999.5 + (rng.next_u64() % 1000) as f64 * 1e-4) * 10f64.powi(e));
            // Times on a millisecond grid and angles: the `{:.6}` columns.
            let k = rng.next_u64() % 10_000_000;
            ties += check(k as f64 * 1e-3);
            ties += check((k as f64 * 1e-7 - 0.5).to_degrees() * 180.0);
            ties += check((d % 1_000_000_000) as f64 * 1e-6 + 5e-7);
        }
        // Ties need a value with an exact decimal form one digit longer than its shortest one
        // (large values with few fractional bits); every other comparison was exact.
        assert!(ties < 20_000, "{ties} ties");
    }

    /// Ryū's text of `x`, `1234.0` written `1234` (what `push_display` wrote with Ryū).
    fn ryu_display(x: f64) -> String {
        let mut b = ryu::Buffer::new();
        let t = b.format_finite(x);
        t.strip_suffix(".0").unwrap_or(t).to_string()
    }

    #[test]
    fn plain_notation_is_ryus_text() {
        // `push_display` takes Żmij's digits within [1e-5, 1e16): the same text as Ryū's
        // (both the shortest digits, the closer of two, the even one at an exact tie), so the
        // tables stay byte for byte what they were.
        let mut rng = SplitMix64::new(29);
        let mut s = String::new();
        let mut check = |x: f64| {
            if (1e-5..1e16).contains(&x.abs()) {
                s.clear();
                push_display(&mut s, x);
                assert_eq!(s, ryu_display(x), "{x:e} ({:#x})", x.to_bits());
            }
        };
        for _ in 0..1_000_000 {
            // Every mantissa and sign at every binary exponent of the range.
            let e = 1023 - 17 + rng.next_u64() % (17 + 54);
            check(f64::from_bits((rng.next_u64() & 0x800f_ffff_ffff_ffff) | (e << 52)));
            // Short decimals and values on a millisecond grid.
            let d = rng.next_u64() % 100_000_000_000;
            check(d as f64 * 10f64.powi((rng.next_u64() % 26) as i32 - 15));
            check((rng.next_u64() % 10_000_000) as f64 * 1e-3);
        }
        // The last one is the exact tie `-2146982844103310.25` of the standard library's test.
        for x in
            [1e-5, 1e16 - 2.0, 0.1, 0.3, 0.30000000000000004, 5e-5, 123456.0, f64::from_bits(0xc31e_82ad_970b_ea39)]
        {
            check(x);
            check(-x);
        }
    }

    #[test]
    fn special_values_match_the_standard_library() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e-6,
            9.9999999995e-7,
            1e15,
            1e16,
            123456.0,
            9.9999999995,
            9.99999999949999,
            0.30000000000000004,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            std::f64::consts::PI,
            1.25,
            2.5e-8,
            -1e-9,
            0.0000005,
            -0.0000005,
            999999999.9999995,
            1e9,
            4.9999995,
        ] {
            assert_eq!(check(x), 0, "{x:e}");
        }
        // The tie found by the random test: ...310.25 lies midway between two 17-digit decimals.
        let x = f64::from_bits(0xc31e_82ad_970b_ea39); // -2146982844103310.25
        let mut s = String::new();
        push_lower_exp(&mut s, x);
        assert_eq!((s.as_str(), format!("{x:e}").as_str()), ("-2.1469828441033102e15", "-2.1469828441033103e15"));
    }
}
