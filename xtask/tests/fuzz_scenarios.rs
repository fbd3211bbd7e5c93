//! Issue #11's property test: the shipped scenario files (and three valid fixtures in
//! `tests/data/` with the schema's other variants) mutated deterministically — every
//! number to 0, negative, NaN, ±inf, 1e308, 5e-324 (integers also to huge counts); every field
//! and map entry removed, duplicated and renamed; an unknown field added to every struct and
//! enum-variant body; truncation; garbage inserted and characters overwritten (fixed seed) —
//! and each case checked as `cargo xtask check` does (parse, validate, build) and, when it is
//! accepted and DEM only, run for at most 768 steps.
//!
//! Asserted for every case: no panic (caught per case), a bounded time (each case on a worker
//! thread with a deadline), every rejection names a field (and, for a value error, a file
//! position), no number in a message longer than 24 characters, no non-finite value accepted
//! (except `dt_max: inf`, documented), an added unknown field always rejected and named, and a
//! run that reports `completed` has only finite figures in its summary JSON.
//!
//! `RODFLOW_FUZZ_VERBOSE=1 cargo test -p xtask --test fuzz_scenarios -- --nocapture` prints
//! every case and its outcome.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use coupling_scheduler::runner::Run;
use coupling_scheduler::scenario::{ScenarioError, parse};

/// The shipped scenarios, and valid fixtures with the variants and optional fields they leave
/// out (so that an unknown field in every enum variant body is tried).
const FILES: [(&str, &str); 5] = [
    ("default.ron", include_str!("../../scenarios/default.ron")),
    ("rod-drop.ron", include_str!("../../scenarios/rod-drop.ron")),
    ("variants-dem.ron", include_str!("data/variants-dem.ron")),
    ("variants-flow.ron", include_str!("data/variants-flow.ron")),
    (
        "variants-flow2.ron",
        include_str!("data/variants-flow2.ron"),
    ),
];

/// The most wall time one case may take (parse, build, and up to 768 run steps).
const CASE_DEADLINE: Duration = Duration::from_secs(20);

/// Replacements of every number.
const NUMBERS: [&str; 8] = ["0", "-1", "NaN", "inf", "-inf", "1e308", "-1e308", "5e-324"];
/// Further replacements of integers (counts).
const COUNTS: [&str; 3] = ["18446744073709551615", "4294967296", "3000000"];
/// Inserted garbage.
const GARBAGE: [&str; 16] = [
    "@", "\u{0}", ")", "(", "]", "[[", "{", "}", ":", ",,", "\"", "/*", "9e999", "-", "Some(", "ÿ",
];

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Num,
    Ident,
    Str,
    Punct(char),
}

#[derive(Debug, Clone, Copy)]
struct Tok {
    start: usize,
    end: usize,
    kind: Kind,
}

/// RON tokens (comments and whitespace skipped), as byte ranges.
fn tokens(src: &str) -> Vec<Tok> {
    let b = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let start = i;
        if c.is_ascii_whitespace() {
            i += 1;
        } else if src[i..].starts_with("//") {
            i += src[i..].find('\n').unwrap_or(b.len() - i);
        } else if src[i..].starts_with("/*") {
            i += src[i..].find("*/").map_or(b.len() - i, |k| k + 2);
        } else if c == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i = (i + 1).min(b.len());
            out.push(Tok {
                start,
                end: i,
                kind: Kind::Str,
            });
        } else if c.is_ascii_digit() || (c == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit))
        {
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_alphanumeric()
                    || b[i] == b'.'
                    || (matches!(b[i], b'-' | b'+') && matches!(b[i - 1], b'e' | b'E')))
            {
                i += 1;
            }
            out.push(Tok {
                start,
                end: i,
                kind: Kind::Num,
            });
        } else if c.is_ascii_alphabetic() || c == b'_' {
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            out.push(Tok {
                start,
                end: i,
                kind: Kind::Ident,
            });
        } else {
            i += src[i..].chars().next().map_or(1, char::len_utf8);
            out.push(Tok {
                start,
                end: i,
                kind: Kind::Punct(c as char),
            });
        }
    }
    out
}

/// The byte range of the entry `key: value` starting at token `k` (a field or a map key),
/// with its trailing comma.
fn entry_span(src: &str, t: &[Tok], k: usize) -> (usize, usize) {
    let mut depth = 0i32;
    let mut j = k + 2;
    while j < t.len() {
        match t[j].kind {
            Kind::Punct('(' | '[' | '{') => depth += 1,
            Kind::Punct(')' | ']' | '}') if depth == 0 => return (t[k].start, t[j].start),
            Kind::Punct(')' | ']' | '}') => depth -= 1,
            Kind::Punct(',') if depth == 0 => return (t[k].start, t[j].end),
            _ => {}
        }
        j += 1;
    }
    (t[k].start, src.len())
}

/// One mutated text and what it must do.
struct Case {
    label: String,
    text: String,
    /// An unknown field was added: the case must be rejected naming it.
    unknown_field: bool,
    /// A non-finite number was written: accepting it is silent nonsense (except `dt_max`).
    non_finite: Option<String>,
}

fn replace(src: &str, (a, b): (usize, usize), with: &str) -> String {
    format!("{}{with}{}", &src[..a], &src[b..])
}

/// A small deterministic generator (64-bit LCG, Knuth's constants).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self, n: usize) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 33) as usize) % n.max(1)
    }
}

fn boundary(src: &str, mut at: usize) -> usize {
    while !src.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// Every mutation of one file.
fn cases(name: &str, src: &str, seed: u64) -> Vec<Case> {
    let t = tokens(src);
    let mut out = Vec::new();
    let case = |label: String, text: String| Case {
        label: format!("{name}: {label}"),
        text,
        unknown_field: false,
        non_finite: None,
    };
    for (k, tok) in t.iter().enumerate() {
        let span = (tok.start, tok.end);
        let at = &src[tok.start..tok.end];
        match tok.kind {
            Kind::Num => {
                let field = (1..=k.min(12))
                    .map(|d| t[k - d])
                    .find(|p| p.kind == Kind::Ident)
                    .map_or("", |p| &src[p.start..p.end]);
                let is_int = !at.contains(['.', 'e', 'E']);
                for v in NUMBERS.iter().chain(if is_int { &COUNTS[..] } else { &[] }) {
                    let mut c = case(
                        format!("number `{at}` at byte {} -> {v}", tok.start),
                        replace(src, span, v),
                    );
                    if v.contains("inf") || v.contains("NaN") {
                        let allowed =
                            field == "dt_max" && !v.contains("NaN") && !v.starts_with('-');
                        if !allowed {
                            c.non_finite = Some(format!("{v} in `{field}`"));
                        }
                    }
                    out.push(c);
                }
                if !at.starts_with('-') {
                    out.push(case(
                        format!("number `{at}` negated"),
                        replace(src, span, &format!("-{at}")),
                    ));
                }
            }
            Kind::Ident | Kind::Str if matches!(t.get(k + 1), Some(n) if n.kind == Kind::Punct(':')) =>
            {
                let (a, b) = entry_span(src, &t, k);
                let entry = &src[a..b];
                out.push(case(format!("`{at}` removed"), replace(src, (a, b), "")));
                let sep = if entry.ends_with(',') { " " } else { ", " };
                out.push(case(
                    format!("`{at}` duplicated"),
                    replace(src, (a, a), &format!("{entry}{sep}")),
                ));
                let renamed = if tok.kind == Kind::Str {
                    format!("{}_x\"", &at[..at.len() - 1])
                } else {
                    format!("{at}_x")
                };
                out.push(case(
                    format!("`{at}` renamed"),
                    replace(src, span, &renamed),
                ));
            }
            Kind::Punct('(')
                if matches!(
                    (t.get(k + 1), t.get(k + 2)),
                    (Some(a), Some(b)) if a.kind == Kind::Ident && b.kind == Kind::Punct(':')
                ) =>
            {
                let mut c = case(
                    format!("unknown field added at byte {}", tok.end),
                    replace(src, (tok.end, tok.end), "bogus_field: 1, "),
                );
                c.unknown_field = true;
                out.push(c);
            }
            _ => {}
        }
    }
    let mut rng = Lcg(seed);
    for k in 0..40 {
        let at = boundary(src, k * src.len() / 40);
        out.push(case(
            format!("truncated at byte {at}"),
            src[..at].to_string(),
        ));
    }
    for _ in 0..60 {
        let at = boundary(src, rng.next(src.len()));
        let g = GARBAGE[rng.next(GARBAGE.len())];
        out.push(case(
            format!("`{}` inserted at byte {at}", g.escape_debug()),
            replace(src, (at, at), g),
        ));
    }
    for _ in 0..40 {
        let at = boundary(src, rng.next(src.len()));
        let end = at + src[at..].chars().next().map_or(0, char::len_utf8);
        let c = (b'!' + rng.next(94) as u8) as char;
        out.push(case(
            format!("byte {at} overwritten with `{c}`"),
            replace(src, (at, end), &c.to_string()),
        ));
    }
    out.push(case(
        "nesting 10000 deep".into(),
        format!("{}{src}", "(".repeat(10000)),
    ));
    out.push(case("empty".into(), String::new()));
    out
}

/// What one case did.
#[derive(Debug)]
enum Outcome {
    Rejected(ScenarioError),
    Accepted { ran: Option<(String, String)> },
}

/// `check`, then up to 768 steps of a DEM-only run: the summary's status and JSON.
fn check_and_run(text: &str) -> Outcome {
    let l = match parse("case.ron", text) {
        Ok(l) => l,
        Err(e) => return Outcome::Rejected(e),
    };
    let coupled = l.scenario.flow.is_some();
    let mut run = match Run::new(l) {
        Ok(r) => r,
        Err(e) => return Outcome::Rejected(e),
    };
    let _ = run.timestep_table();
    let _ = run.estimate().to_string();
    if coupled {
        return Outcome::Accepted { ran: None };
    }
    let asks = std::cell::Cell::new(0u32);
    let stop = || {
        asks.set(asks.get() + 1);
        asks.get() > 3
    };
    let summary = run.execute_until(&stop, |_| {});
    let json = serde_json::to_string_pretty(&summary).expect("a summary serialises");
    Outcome::Accepted {
        ran: Some((summary.status.clone(), json)),
    }
}

/// The problem with a case's outcome, if any.
fn judge(case: &Case, outcome: &Outcome) -> Option<String> {
    match outcome {
        Outcome::Rejected(e) => {
            let msg = e.to_string();
            let field = match e {
                ScenarioError::Invalid { field, pos, .. } => {
                    if pos == "?" {
                        return Some(format!("rejection without a position: {msg}"));
                    }
                    field
                }
                ScenarioError::Parse { field, .. } => field,
                ScenarioError::Read { .. } => return Some(format!("read error: {msg}")),
            };
            if field.is_empty() {
                return Some(format!("rejection naming no field: {msg}"));
            }
            if case.unknown_field && !field.ends_with("bogus_field") {
                return Some(format!(
                    "unknown field rejected but `{field}` named instead of `…bogus_field`: {msg}"
                ));
            }
            let longest = msg
                .split(|c: char| !(c.is_ascii_digit() || c == '.'))
                .map(str::len)
                .max()
                .unwrap_or(0);
            (longest > 24).then(|| format!("a {longest}-character number in: {msg}"))
        }
        Outcome::Accepted { ran } => {
            if case.unknown_field {
                return Some("an unknown field was accepted".into());
            }
            if let Some(what) = &case.non_finite {
                return Some(format!("a non-finite value was accepted: {what}"));
            }
            match ran {
                Some((status, json)) if status == "completed" => {
                    let v: serde_json::Value =
                        serde_json::from_str(json).expect("the summary JSON parses");
                    let nulls = json.matches("null").count();
                    let allowed = usize::from(v["diagnosis"].is_null());
                    (nulls > allowed).then(|| {
                        format!("a `completed` summary with {nulls} null (non-finite) figures")
                    })
                }
                _ => None,
            }
        }
    }
}

#[test]
fn mutated_scenarios_never_panic_hang_or_pass_nonsense() {
    let t0 = Instant::now();
    for (name, src) in FILES {
        let l = parse(name, src).unwrap_or_else(|e| panic!("base file {name} refused: {e}"));
        Run::new(l).unwrap_or_else(|e| panic!("base file {name} does not build: {e}"));
    }
    let all: Vec<Case> = FILES
        .iter()
        .enumerate()
        .flat_map(|(k, (name, src))| cases(name, src, 0x5eed_0000 + k as u64))
        .collect();
    let total = all.len();
    let (mut rejected, mut accepted, mut ran) = (0usize, 0usize, 0usize);
    let mut failures = Vec::new();
    let mut slowest = (Duration::ZERO, String::new());
    for case in all {
        let (tx, rx) = mpsc::channel();
        let text = case.text.clone();
        let started = Instant::now();
        std::thread::Builder::new()
            .stack_size(8 << 20)
            .spawn(move || {
                let r = std::panic::catch_unwind(|| check_and_run(&text));
                let _ = tx.send(r.map_err(|p| {
                    p.downcast_ref::<String>()
                        .cloned()
                        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_default()
                }));
            })
            .expect("worker thread");
        let verbose = std::env::var_os("RODFLOW_FUZZ_VERBOSE").is_some();
        match rx.recv_timeout(CASE_DEADLINE) {
            Err(_) => failures.push(format!(
                "{}: no result within {CASE_DEADLINE:?} (hang)",
                case.label
            )),
            Ok(Err(p)) => failures.push(format!("{}: panicked: {p}", case.label)),
            Ok(Ok(outcome)) => {
                let d = started.elapsed();
                if verbose {
                    let what = match &outcome {
                        Outcome::Rejected(e) => format!("rejected: {e}"),
                        Outcome::Accepted { ran: Some((s, _)) } => format!("ran: {s}"),
                        Outcome::Accepted { ran: None } => "accepted".into(),
                    };
                    println!("{} => {what}", case.label);
                }
                if d > slowest.0 {
                    slowest = (d, case.label.clone());
                }
                match &outcome {
                    Outcome::Rejected(_) => rejected += 1,
                    Outcome::Accepted { ran: r } => {
                        accepted += 1;
                        ran += usize::from(r.is_some());
                    }
                }
                if let Some(why) = judge(&case, &outcome) {
                    failures.push(format!("{}: {why}", case.label));
                }
            }
        }
    }
    println!(
        "{total} cases in {:.1} s: {rejected} rejected, {accepted} accepted ({ran} run for up to \
         768 steps); slowest {:.3} s ({}); {} failures",
        t0.elapsed().as_secs_f64(),
        slowest.0.as_secs_f64(),
        slowest.1,
        failures.len()
    );
    assert!(
        total > 1000,
        "expected more than 1000 cases, generated {total}"
    );
    assert!(
        failures.is_empty(),
        "{} of {total} cases failed (expected 0):\n{}",
        failures.len(),
        failures.join("\n")
    );
}
