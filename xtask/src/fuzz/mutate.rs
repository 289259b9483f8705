//! The mutator: byte flips, boundary integers in binary headers and in decimal numbers of
//! text formats, dictionary tokens, line and range edits, splices and truncation.
//!
//! Not coverage-guided (coverage needs nightly's sanitizer instrumentation); instead the
//! driver keeps inputs that produce an error not seen before, which walks the loaders'
//! validation step by step, and the numeric and dictionary edits aim at the fields hostile
//! files abuse: lengths, counts, offsets and indices.

/// A small, fast, seedable generator (SplitMix64): the same seed gives the same inputs.
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9e37_79b9_7f4a_7c15)
    }

    /// The next 64 random bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// 32-bit values at the edges of what lengths, counts and indices can hold.
const INT32: [u32; 14] = [
    0,
    1,
    2,
    3,
    4,
    12,
    0x7f,
    0xff,
    0xffff,
    0x1_0000,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_fffe,
    0xffff_ffff,
];

/// Decimal replacements for numbers in text formats.
const NUMBERS: [&str; 22] = [
    "0",
    "1",
    "-1",
    "2",
    "3",
    "-0",
    "0.5",
    "255",
    "256",
    "65535",
    "65536",
    "2147483647",
    "-2147483648",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999999",
    "1e39",
    "-1e39",
    "1e-45",
    "nan",
    "inf",
];

/// One mutated copy of `input`; `pool` supplies splice partners, `dict` tokens to insert.
/// For text formats (`text`), half the mutants only have numbers replaced: the syntax stays
/// valid, so they reach the checks behind the parser (indices, counts, lengths).
pub fn mutate(input: &[u8], pool: &[Vec<u8>], dict: &[&str], text: bool, rng: &mut Rng) -> Vec<u8> {
    let mut out = input.to_vec();
    let rounds = 1 + rng.below(4);
    let gentle = text && rng.below(2) == 0;
    for _ in 0..rounds {
        if gentle {
            let at = rng.below(out.len().max(1));
            replace_number(&mut out, at, rng);
        } else {
            step(&mut out, pool, dict, rng);
        }
    }
    out
}

fn step(out: &mut Vec<u8>, pool: &[Vec<u8>], dict: &[&str], rng: &mut Rng) {
    if out.is_empty() {
        out.extend_from_slice(rng.pick(dict).as_bytes());
        return;
    }
    let len = out.len();
    let at = rng.below(len);
    match rng.below(12) {
        0 => out[at] ^= 1 << rng.below(8),
        1 => out[at] = *rng.pick(&[0u8, 0xff, 0x7f, 0x80, b'0', b'9', b'-', b'"']),
        2 | 3 => {
            // A 32-bit field, aligned half the time (headers are).
            let at = if rng.below(2) == 0 { at & !3 } else { at };
            let v = match rng.below(3) {
                0 => *rng.pick(&INT32),
                // Off by one around a boundary.
                1 => rng
                    .pick(&INT32)
                    .wrapping_add(rng.below(3) as u32)
                    .wrapping_sub(1),
                _ => float_bits(rng),
            };
            write_at(out, at, &v.to_le_bytes());
        }
        4 => {
            let v = *rng.pick(&[f64::NAN, f64::INFINITY, -1.0, 1e300, 0.0]);
            write_at(out, at & !7, &v.to_le_bytes());
        }
        5 | 6 => replace_number(out, at, rng),
        7 => {
            let tok = rng.pick(dict).as_bytes();
            let at = line_start(out, at);
            out.splice(at..at, tok.iter().copied());
        }
        8 => out.truncate(at),
        9 => {
            let end = (at + 1 + rng.below(64)).min(len);
            out.drain(at..end);
        }
        10 => {
            let end = (at + 1 + rng.below(256)).min(len);
            let chunk: Vec<u8> = out[at..end].to_vec();
            let to = rng.below(out.len() + 1);
            out.splice(to..to, chunk);
        }
        _ => {
            let other = rng.pick(pool);
            if !other.is_empty() {
                let from = rng.below(other.len());
                out.truncate(at);
                out.extend_from_slice(&other[from..]);
            }
        }
    }
}

fn float_bits(rng: &mut Rng) -> u32 {
    rng.pick(&[
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        -1.0,
        1e30,
        0.0,
        f32::MIN_POSITIVE,
    ])
    .to_bits()
}

fn write_at(out: &mut [u8], at: usize, bytes: &[u8]) {
    for (k, b) in bytes.iter().enumerate() {
        if let Some(slot) = out.get_mut(at + k) {
            *slot = *b;
        }
    }
}

/// The start of the line containing byte `at` (dictionary tokens go at line starts, where
/// text formats take statements).
fn line_start(out: &[u8], at: usize) -> usize {
    out[..at]
        .iter()
        .rposition(|&c| c == b'\n')
        .map_or(0, |p| p + 1)
}

/// Replaces the decimal number nearest after `at` with a boundary value.
fn replace_number(out: &mut Vec<u8>, at: usize, rng: &mut Rng) {
    if at >= out.len() {
        return;
    }
    let is_num = |c: u8| c.is_ascii_digit() || matches!(c, b'-' | b'.' | b'e' | b'E' | b'+');
    let Some(start) = out[at..]
        .iter()
        .position(|c| c.is_ascii_digit())
        .map(|p| p + at)
    else {
        return;
    };
    let start = out[..start]
        .iter()
        .rposition(|&c| !is_num(c))
        .map_or(0, |p| p + 1);
    let end = out[start..]
        .iter()
        .position(|&c| !is_num(c))
        .map_or(out.len(), |p| p + start);
    out.splice(start..end, rng.pick(&NUMBERS).bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_mutants_and_numbers_are_replaced_whole() {
        let pool = vec![b"{\"count\": 36, \"byteOffset\": 12}".to_vec()];
        let run = |seed| {
            let mut rng = Rng::new(seed);
            (0..50)
                .map(|_| mutate(&pool[0], &pool, &["x"], true, &mut rng))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
        let mut rng = Rng::new(1);
        for _ in 0..100 {
            let mut s = b"a 36 b".to_vec();
            replace_number(&mut s, 0, &mut rng);
            let text = String::from_utf8(s).unwrap();
            let mid = text
                .strip_prefix("a ")
                .and_then(|t| t.strip_suffix(" b"))
                .unwrap();
            assert!(NUMBERS.contains(&mid), "{text}");
        }
    }
}
