//! Source positions of values in a RON document, by field path.
//!
//! serde reports syntax and type errors with a line:column, but a semantic error found after
//! deserialisation (a negative radius, a time step above the stability limit) only knows the
//! field path (`rods[1].radius`). [`locate`] scans the RON text once and maps every value's path
//! to the position where the value starts, so those errors can name the file position too.
//! [`scan`] also records where each field name and map key is written (to name the field a
//! syntax error is in, [`path_at`]) and every key written twice in one map or struct
//! ([`Duplicate`]: serde would keep the last one silently for a map).

use std::collections::HashMap;

/// A 1-based line and column in the source text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pos {
    /// Line, 1-based.
    pub line: usize,
    /// Column, 1-based (in characters).
    pub col: usize,
}

impl std::fmt::Display for Pos {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.line, self.col)
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Str(String),
    Other,
    Open(char),
    Close,
    Colon,
    Comma,
}

fn tokenize(src: &str) -> Vec<(Tok, Pos)> {
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line, mut col) = (0usize, 1usize, 1usize);
    let advance = |i: &mut usize, line: &mut usize, col: &mut usize| {
        let c = chars[*i];
        *i += 1;
        if c == '\n' {
            *line += 1;
            *col = 1;
        } else {
            *col += 1;
        }
    };
    while i < chars.len() {
        let c = chars[i];
        let pos = Pos { line, col };
        if c.is_whitespace() {
            advance(&mut i, &mut line, &mut col);
        } else if c == '/' && chars.get(i + 1) == Some(&'/') {
            while i < chars.len() && chars[i] != '\n' {
                advance(&mut i, &mut line, &mut col);
            }
        } else if c == '/' && chars.get(i + 1) == Some(&'*') {
            let mut depth = 0usize;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    advance(&mut i, &mut line, &mut col);
                    advance(&mut i, &mut line, &mut col);
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    advance(&mut i, &mut line, &mut col);
                    advance(&mut i, &mut line, &mut col);
                    if depth == 0 {
                        break;
                    }
                } else {
                    advance(&mut i, &mut line, &mut col);
                }
            }
        } else if c == '"' {
            let mut s = String::new();
            advance(&mut i, &mut line, &mut col);
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' && i + 1 < chars.len() {
                    advance(&mut i, &mut line, &mut col);
                }
                s.push(chars[i]);
                advance(&mut i, &mut line, &mut col);
            }
            if i < chars.len() {
                advance(&mut i, &mut line, &mut col);
            }
            out.push((Tok::Str(s), pos));
        } else if c == '(' || c == '[' || c == '{' {
            out.push((Tok::Open(c), pos));
            advance(&mut i, &mut line, &mut col);
        } else if c == ')' || c == ']' || c == '}' {
            out.push((Tok::Close, pos));
            advance(&mut i, &mut line, &mut col);
        } else if c == ':' {
            out.push((Tok::Colon, pos));
            advance(&mut i, &mut line, &mut col);
        } else if c == ',' {
            out.push((Tok::Comma, pos));
            advance(&mut i, &mut line, &mut col);
        } else if c.is_alphabetic() || c == '_' {
            let mut s = String::new();
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                s.push(chars[i]);
                advance(&mut i, &mut line, &mut col);
            }
            out.push((Tok::Ident(s), pos));
        } else {
            // numbers, signs, chars: one opaque token until a delimiter
            while i < chars.len()
                && !chars[i].is_whitespace()
                && !matches!(
                    chars[i],
                    '(' | ')' | '[' | ']' | '{' | '}' | ':' | ',' | '"'
                )
            {
                advance(&mut i, &mut line, &mut col);
            }
            out.push((Tok::Other, pos));
        }
    }
    out
}

/// A key written twice in one map (or one struct's field list).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Duplicate {
    /// Field path of the repeated entry, e.g. `materials."gel"`.
    pub path: String,
    /// Where the key is first written.
    pub first: Pos,
    /// Where it is written again.
    pub again: Pos,
}

/// What one pass over the text finds: value positions, key positions and repeated keys.
#[derive(Debug, Clone, Default)]
pub struct Scan {
    /// Position where each value starts, by field path.
    pub values: HashMap<String, Pos>,
    /// Position of each field name or map key, by the field path it introduces.
    pub keys: HashMap<String, Pos>,
    /// Keys written twice in one map or struct, in text order.
    pub duplicates: Vec<Duplicate>,
}

/// Deepest nesting followed; deeper values are skipped token by token (ron refuses them
/// anyway), so hostile text cannot overflow the stack.
const MAX_DEPTH: usize = 128;

struct Parser {
    toks: Vec<(Tok, Pos)>,
    k: usize,
    depth: usize,
    map: HashMap<String, Pos>,
    keys: HashMap<String, Pos>,
    dups: Vec<Duplicate>,
}

impl Parser {
    fn peek(&self, o: usize) -> Option<&Tok> {
        self.toks.get(self.k + o).map(|t| &t.0)
    }

    fn value(&mut self, path: &str) {
        if self.depth >= MAX_DEPTH {
            self.k += 1;
            return;
        }
        self.depth += 1;
        self.value_inner(path);
        self.depth -= 1;
    }

    fn value_inner(&mut self, path: &str) {
        let Some((tok, pos)) = self.toks.get(self.k).cloned() else {
            return;
        };
        self.map.entry(path.to_string()).or_insert(pos);
        match tok {
            Tok::Ident(_) => {
                self.k += 1;
                if let Some(Tok::Open('(')) = self.peek(0) {
                    self.k += 1;
                    self.paren_body(path);
                }
            }
            Tok::Open('(') => {
                self.k += 1;
                self.paren_body(path);
            }
            Tok::Open('[') => {
                self.k += 1;
                let mut idx = 0;
                loop {
                    match self.peek(0) {
                        None => return,
                        Some(Tok::Close) => {
                            self.k += 1;
                            return;
                        }
                        Some(Tok::Comma) => self.k += 1,
                        _ => {
                            self.value(&format!("{path}[{idx}]"));
                            idx += 1;
                        }
                    }
                }
            }
            Tok::Open(_) => {
                // map: key: value
                self.k += 1;
                let mut seen = HashMap::new();
                loop {
                    match self.peek(0).cloned() {
                        None => return,
                        Some(Tok::Close) => {
                            self.k += 1;
                            return;
                        }
                        Some(Tok::Comma) => self.k += 1,
                        Some(Tok::Str(key)) | Some(Tok::Ident(key)) => {
                            let at = self.toks[self.k].1;
                            let child = join(path, &format!("{key:?}"));
                            self.key(&mut seen, &child, at);
                            self.k += 1;
                            if let Some(Tok::Colon) = self.peek(0) {
                                self.k += 1;
                            }
                            self.value(&child);
                        }
                        _ => {
                            self.value(&format!("{path}[?]"));
                            if let Some(Tok::Colon) = self.peek(0) {
                                self.k += 1;
                                self.value(&format!("{path}[?]"));
                            }
                        }
                    }
                }
            }
            _ => self.k += 1,
        }
    }

    /// Records a key at `at` for `child`, and a duplicate if `seen` has it already.
    fn key(&mut self, seen: &mut HashMap<String, Pos>, child: &str, at: Pos) {
        self.keys.entry(child.to_string()).or_insert(at);
        if let Some(&first) = seen.get(child) {
            self.dups.push(Duplicate {
                path: child.to_string(),
                first,
                again: at,
            });
        } else {
            seen.insert(child.to_string(), at);
        }
    }

    fn paren_body(&mut self, path: &str) {
        let mut idx = 0;
        let mut seen = HashMap::new();
        loop {
            match (self.peek(0).cloned(), self.peek(1).cloned()) {
                (None, _) => return,
                (Some(Tok::Close), _) => {
                    self.k += 1;
                    return;
                }
                (Some(Tok::Comma), _) => self.k += 1,
                (Some(Tok::Ident(name)), Some(Tok::Colon)) => {
                    let at = self.toks[self.k].1;
                    let child = join(path, &name);
                    self.key(&mut seen, &child, at);
                    self.k += 2;
                    self.value(&child);
                }
                _ => {
                    self.value(&format!("{path}.{idx}"));
                    idx += 1;
                }
            }
        }
    }
}

fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

/// Maps every value's field path (`rods[0].radius`, `materials."rod".density`, tuple elements
/// as `.0`, `.1`) to the position where the value starts. Tolerant of syntax errors: what
/// cannot be parsed is skipped.
pub fn locate(src: &str) -> HashMap<String, Pos> {
    scan(src).values
}

/// One pass over the text: [`locate`]'s value positions, the key positions and the keys
/// written twice. Tolerant of syntax errors like [`locate`].
pub fn scan(src: &str) -> Scan {
    let mut p = Parser {
        toks: tokenize(src),
        k: 0,
        depth: 0,
        map: HashMap::new(),
        keys: HashMap::new(),
        dups: Vec::new(),
    };
    while p.k < p.toks.len() {
        let before = p.k;
        p.value("");
        if p.k == before {
            p.k += 1;
        }
    }
    Scan {
        values: p.map,
        keys: p.keys,
        duplicates: p.dups,
    }
}

/// The field path written last at or before `pos` (a key, a repeated key or a value), the most
/// specific one on a tie: the field a syntax or type error at `pos` is in. `None` before the first field.
pub fn path_at(scan: &Scan, pos: Pos) -> Option<String> {
    let at = |p: &Pos| (p.line, p.col);
    let again = scan.duplicates.iter().map(|d| (&d.path, &d.again));
    scan.keys
        .iter()
        .chain(&scan.values)
        .chain(again)
        .filter(|(path, p)| !path.is_empty() && at(p) <= at(&pos))
        .max_by(|(pa, a), (pb, b)| {
            at(a)
                .cmp(&at(b))
                .then(pa.len().cmp(&pb.len()))
                .then(pb.cmp(pa))
        })
        .map(|(path, _)| path.clone())
}

/// The position of `path`, or of its longest located prefix (a missing field is reported at
/// its parent).
pub fn position_of(map: &HashMap<String, Pos>, path: &str) -> Option<Pos> {
    let mut p = path.to_string();
    loop {
        if let Some(pos) = map.get(&p) {
            return Some(*pos);
        }
        let cut = p.rfind(['.', '['])?;
        p.truncate(cut);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_fields_indices_and_map_keys() {
        let src = "Scenario(\n  name: \"x\",\n  rods: [\n    (radius: 1.0, centreline: Straight(start: (0.0, 1.0, 2.0))),\n    (radius: -2.0),\n  ],\n  materials: { \"rod\": (density: 5.0) },\n)";
        let m = locate(src);
        assert_eq!(m.get("name"), Some(&Pos { line: 2, col: 9 }));
        assert_eq!(m.get("rods[1].radius"), Some(&Pos { line: 5, col: 14 }));
        assert_eq!(
            m.get("rods[0].centreline.start.1"),
            Some(&Pos { line: 4, col: 53 })
        );
        assert_eq!(
            m.get("materials.\"rod\".density"),
            Some(&Pos { line: 7, col: 33 })
        );
        assert_eq!(
            position_of(&m, "rods[1].missing"),
            Some(Pos { line: 5, col: 5 })
        );
    }

    #[test]
    fn repeated_keys_are_found_in_maps_and_structs() {
        let src =
            "S(\n  m: { \"a\": (x: 1), \"b\": (x: 2), \"a\": (x: 3) },\n  t: (end: 1, end: 2),\n)";
        let s = scan(src);
        let paths: Vec<_> = s.duplicates.iter().map(|d| d.path.as_str()).collect();
        assert_eq!(
            paths,
            ["m.\"a\"", "t.end"],
            "duplicates found: {:?}",
            s.duplicates
        );
        assert_eq!(
            (s.duplicates[0].first, s.duplicates[0].again),
            (Pos { line: 2, col: 8 }, Pos { line: 2, col: 34 }),
            "positions of the first and the repeated key"
        );
        assert_eq!(
            path_at(&s, Pos { line: 3, col: 17 }).as_deref(),
            Some("t.end"),
            "path at the second `end`"
        );
    }
}
