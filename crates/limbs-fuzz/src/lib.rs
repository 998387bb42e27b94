//! # limbs-fuzz
//!
//! Property-based fuzzing (proptest) of every parser that reads users' input: scenario and
//! training configs (TOML) and `--set` overrides, episode recordings (JSON), checkpoints
//! (safetensors with a JSON header) and the resume of a run from one, and the logs that
//! `limbs plot` reads. Each fuzzer in `tests/` starts from valid input, applies a few random
//! edits ([`TextEdit`] on the text or bytes, [`JsonEdit`] on the parsed document), feeds the
//! result to the parser and, where it is accepted, to what runs on it (an arena, a policy,
//! the renderer, the plots). The property is always at least this: no input panics; bad
//! input is an error. (The command line's numeric options are fuzzed beside the `limbs`
//! binary, in `limbs-cli`'s unit tests, with [`fuzz`] and [`EXTREMES`].)
//!
//! `LIMBS_FUZZ_CASES` sets the inputs per fuzzer ([`cases`]; 256 by default, as the test
//! suite runs them): `LIMBS_FUZZ_CASES=100000 cargo test --release -p limbs-fuzz -p
//! limbs-cli` is the long run whose times the README records.

use proptest::prelude::*;
use serde_json::Value;

/// What a parser made of one input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Refused with an error.
    Rejected,
    /// Accepted, and what runs on it ran.
    Accepted,
}

/// Runs `check` on [`cases`] inputs drawn from `strategy` and prints how many were accepted
/// and rejected; panics (failing the test) with proptest's minimal failing input if any
/// input panicked.
pub fn fuzz<S: Strategy>(name: &str, strategy: S, check: impl Fn(S::Value) -> Outcome) {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let config = ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    let accepted = AtomicUsize::new(0);
    let total = AtomicUsize::new(0);
    let mut runner = proptest::test_runner::TestRunner::new(config);
    let result = runner.run(&strategy, |input| {
        total.fetch_add(1, Ordering::Relaxed);
        if check(input) == Outcome::Accepted {
            accepted.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    });
    let (n, a) = (total.into_inner(), accepted.into_inner());
    println!(
        "fuzz {name}: {n} inputs, {a} accepted and exercised, {} rejected with an error, no panic",
        n - a
    );
    if let Err(e) = result {
        panic!("fuzz {name}: {e}");
    }
}

/// Inputs per fuzzer: `LIMBS_FUZZ_CASES`, else 256.
pub fn cases() -> u32 {
    std::env::var("LIMBS_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}

/// Literals that break careless code: zero, negatives, huge and tiny magnitudes, the
/// non-finite values TOML can spell, integer extremes, wrong types.
pub const EXTREMES: &[&str] = &[
    "0",
    "-1",
    "1",
    "2",
    "1e30",
    "-1e30",
    "1e-30",
    "1e39",
    "3.4e38",
    "nan",
    "inf",
    "-inf",
    "0.0",
    "-0.0",
    "255",
    "256",
    "65536",
    "4294967296",
    "18446744073709551615",
    "-9223372036854775808",
    "9223372036854775807",
    "2000",
    "1000000",
    "\"\"",
    "\"chain\"",
    "\"../../x\"",
    "true",
    "[]",
    "{}",
    "null",
];

/// One edit of a text or byte string. Positions are fractions (per 65,536) of the length,
/// so that an edit means something for any input.
#[derive(Debug, Clone)]
pub enum TextEdit {
    /// Overwrite one byte.
    Replace { at: u16, byte: u8 },
    /// Insert one byte.
    Insert { at: u16, byte: u8 },
    /// Delete up to `len` bytes.
    Delete { at: u16, len: u8 },
    /// Replace the `nth` literal (a number, a quoted string, `true`/`false`) by
    /// `EXTREMES[value]`.
    Literal { nth: u16, value: usize },
    /// Drop the `nth` line.
    DeleteLine { nth: u16 },
    /// Repeat the `nth` line.
    DuplicateLine { nth: u16 },
    /// Keep only the first `keep`/65,536 of the input.
    Truncate { keep: u16 },
}

/// A strategy of 1 to 4 [`TextEdit`]s, literal replacements weighted up (they reach the
/// validation of every field rather than the syntax).
pub fn text_edits() -> impl Strategy<Value = Vec<TextEdit>> {
    let edit = prop_oneof![
        2 => (any::<u16>(), any::<u8>()).prop_map(|(at, byte)| TextEdit::Replace { at, byte }),
        1 => (any::<u16>(), any::<u8>()).prop_map(|(at, byte)| TextEdit::Insert { at, byte }),
        1 => (any::<u16>(), any::<u8>()).prop_map(|(at, len)| TextEdit::Delete { at, len }),
        8 => (any::<u16>(), 0..EXTREMES.len()).prop_map(|(nth, value)| TextEdit::Literal { nth, value }),
        1 => any::<u16>().prop_map(|nth| TextEdit::DeleteLine { nth }),
        1 => any::<u16>().prop_map(|nth| TextEdit::DuplicateLine { nth }),
        1 => any::<u16>().prop_map(|keep| TextEdit::Truncate { keep }),
    ];
    prop::collection::vec(edit, 1..=4)
}

fn position(frac: u16, len: usize) -> usize {
    (frac as usize * len) >> 16
}

/// Byte ranges of the literals of a TOML or JSON text: numbers (and `nan`/`inf`), quoted
/// strings, `true` and `false`.
pub fn literal_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        let starts_number =
            c.is_ascii_digit() || (c == b'-' && text.get(i + 1).is_some_and(u8::is_ascii_digit));
        if c == b'"' {
            let mut j = i + 1;
            while j < text.len() && text[j] != b'"' {
                j += if text[j] == b'\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(text.len());
            spans.push((i, end));
            i = end;
        } else if starts_number
            && (i == 0 || !(text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_'))
        {
            let mut j = i + 1;
            while j < text.len() && (text[j].is_ascii_alphanumeric() || b".+-_".contains(&text[j]))
            {
                j += 1;
            }
            spans.push((i, j));
            i = j;
        } else if text[i..].starts_with(b"true") || text[i..].starts_with(b"false") {
            let len = if c == b't' { 4 } else { 5 };
            spans.push((i, i + len));
            i += len;
        } else {
            i += 1;
        }
    }
    spans
}

/// Applies `edits` in order to `input`.
pub fn apply_text(input: &[u8], edits: &[TextEdit]) -> Vec<u8> {
    let mut out = input.to_vec();
    for e in edits {
        let n = out.len();
        match *e {
            TextEdit::Replace { at, byte } if n > 0 => {
                let k = position(at, n);
                out[k] = byte;
            }
            TextEdit::Insert { at, byte } => out.insert(position(at, n + 1), byte),
            TextEdit::Delete { at, len } if n > 0 => {
                let k = position(at, n);
                out.drain(k..(k + len as usize).min(n));
            }
            TextEdit::Literal { nth, value } => {
                let spans = literal_spans(&out);
                if !spans.is_empty() {
                    let (a, b) = spans[nth as usize % spans.len()];
                    out.splice(a..b, EXTREMES[value].bytes());
                }
            }
            TextEdit::DeleteLine { nth } | TextEdit::DuplicateLine { nth } => {
                let mut lines: Vec<Vec<u8>> =
                    out.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
                let k = nth as usize % lines.len();
                if matches!(e, TextEdit::DeleteLine { .. }) {
                    lines.remove(k);
                } else {
                    let l = lines[k].clone();
                    lines.insert(k, l);
                }
                out = lines.join(&b'\n');
            }
            TextEdit::Truncate { keep } => out.truncate(position(keep, n)),
            _ => {}
        }
    }
    out
}

/// One structural edit of a JSON document. `nth` picks among the candidates in document
/// order (modulo their number).
#[derive(Debug, Clone)]
pub enum JsonEdit {
    /// Replace the `nth` leaf (number, string, bool, null) by [`json_extreme`]`(value)`.
    Leaf { nth: u16, value: usize },
    /// Cut the `nth` array to `keep` entries.
    ShortenArray { nth: u16, keep: u8 },
    /// Append a copy of the `nth` array's first entry.
    GrowArray { nth: u16 },
    /// Remove the `nth` object's first key (every object of a struct: a missing field).
    RemoveKey { nth: u16 },
}

/// A strategy of 1 to 4 [`JsonEdit`]s.
pub fn json_edits() -> impl Strategy<Value = Vec<JsonEdit>> {
    let edit = prop_oneof![
        6 => (any::<u16>(), 0..JSON_EXTREMES).prop_map(|(nth, value)| JsonEdit::Leaf { nth, value }),
        2 => (any::<u16>(), any::<u8>()).prop_map(|(nth, keep)| JsonEdit::ShortenArray { nth, keep: keep % 4 }),
        1 => any::<u16>().prop_map(|nth| JsonEdit::GrowArray { nth }),
        1 => any::<u16>().prop_map(|nth| JsonEdit::RemoveKey { nth }),
    ];
    prop::collection::vec(edit, 1..=4)
}

/// Number of values [`json_extreme`] has.
pub const JSON_EXTREMES: usize = 14;

/// The `k`-th extreme JSON value (`k < JSON_EXTREMES`).
pub fn json_extreme(k: usize) -> Value {
    match k {
        0 => Value::from(0),
        1 => Value::from(-1),
        2 => Value::from(1e30),
        3 => Value::from(-1e30),
        4 => Value::from(1e39),
        5 => Value::from(1e-39),
        6 => Value::from(u64::MAX),
        7 => Value::from(i64::MIN),
        8 => Value::from(4_294_967_296u64),
        9 => Value::Null,
        10 => Value::from(""),
        11 => Value::from(true),
        12 => Value::Array(Vec::new()),
        _ => Value::Object(Default::default()),
    }
}

fn visit<'a>(v: &'a mut Value, out: &mut Vec<&'a mut Value>, want: fn(&Value) -> bool) {
    // A match is taken whole: its children are not candidates too (they would alias it).
    if want(v) {
        out.push(v);
        return;
    }
    match v {
        Value::Array(a) => a.iter_mut().for_each(|x| visit(x, out, want)),
        Value::Object(o) => o.values_mut().for_each(|x| visit(x, out, want)),
        _ => {}
    }
}

/// The `nth` (modulo their count) node for which `want` holds, not descending into a match.
fn nth_node(v: &mut Value, nth: u16, want: fn(&Value) -> bool) -> Option<&mut Value> {
    let mut all = Vec::new();
    visit(v, &mut all, want);
    if all.is_empty() {
        return None;
    }
    let k = nth as usize % all.len();
    all.into_iter().nth(k)
}

/// Applies `edits` in order to `doc`.
pub fn apply_json(doc: &mut Value, edits: &[JsonEdit]) {
    for e in edits {
        match *e {
            JsonEdit::Leaf { nth, value } => {
                if let Some(x) = nth_node(doc, nth, |v| !(v.is_array() || v.is_object())) {
                    *x = json_extreme(value);
                }
            }
            JsonEdit::ShortenArray { nth, keep } => {
                if let Some(Value::Array(a)) =
                    nth_node(doc, nth, |v| v.as_array().is_some_and(|a| !a.is_empty()))
                {
                    a.truncate(keep as usize);
                }
            }
            JsonEdit::GrowArray { nth } => {
                if let Some(Value::Array(a)) =
                    nth_node(doc, nth, |v| v.as_array().is_some_and(|a| !a.is_empty()))
                {
                    let first = a[0].clone();
                    a.push(first);
                }
            }
            JsonEdit::RemoveKey { nth } => {
                if let Some(Value::Object(o)) =
                    nth_node(doc, nth, |v| v.as_object().is_some_and(|o| !o.is_empty()))
                {
                    let k = o.keys().next().cloned().expect("non-empty");
                    o.remove(&k);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literals_are_found_in_toml_and_json() {
        let toml = b"a = 1.5\nb = \"x\\\"y\"\nc = [-2, 3e4]\nd = true\nkey_2 = 4";
        let s: Vec<&str> = literal_spans(toml)
            .iter()
            .map(|&(a, b)| std::str::from_utf8(&toml[a..b]).unwrap())
            .collect();
        assert_eq!(s, ["1.5", "\"x\\\"y\"", "-2", "3e4", "true", "4"]);
        let out = apply_text(toml, &[TextEdit::Literal { nth: 0, value: 9 }]);
        assert!(out.starts_with(b"a = nan\n"));
    }

    #[test]
    fn json_edits_reach_leaves_and_arrays() {
        let mut v: Value = serde_json::json!({"a": [1, 2, 3], "b": {"c": 4}});
        apply_json(&mut v, &[JsonEdit::ShortenArray { nth: 0, keep: 1 }]);
        assert_eq!(v["a"], serde_json::json!([1]));
        apply_json(&mut v, &[JsonEdit::Leaf { nth: 1, value: 9 }]);
        assert_eq!(v["b"]["c"], Value::Null);
    }
}
