//! `sinew::io::numfmt` writes exactly what Rust's `{:.Ne}` and `{:.N}` write, and the same shortest digits
//! as `{}` and `{:e}` (at an exact tie between two shortest decimals Ryū keeps the even
//! digit, the standard library rounds up: both read back to the value).

use sinew::io::numfmt::{push_display, push_fixed, push_lower_exp, push_sci};
use sinew::math::SplitMix64;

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
