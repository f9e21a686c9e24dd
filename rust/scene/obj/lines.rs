//! Line-level views of an OBJ file's text, for what tobj does not say or does not take.
//!
//! tobj reports a parse error as a bare kind (`PositionParseError`, `FaceVertexOutOfBounds`...)
//! with no line. `find` scans the text for the first line of the kind the error names and applies
//! tobj's own rule for it, so the message can say `line N: <text>`. The rest repairs spellings
//! that are valid OBJ but that tobj refuses or misreads, before tobj sees the text: a UTF-8 byte
//! order mark, lone `\r` line ends (classic Mac), `vt u` with `v` left out (it defaults to 0).
//! Lines are numbered from 1 and split as tobj splits them (`\n`, a trailing `\r` dropped).

use std::borrow::Cow;

/// The longest line text quoted in a message.
const QUOTE: usize = 80;

/// The lines of `text` with their numbers (from 1), as tobj reads them.
fn numbered(text: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    text.split(|&b| b == b'\n')
        .map(|l| l.strip_suffix(b"\r").unwrap_or(l))
        .enumerate()
        .map(|(i, l)| (i + 1, l))
}

/// `line N: <text>` (the text cut to `QUOTE` characters).
fn cite(n: usize, line: &[u8]) -> String {
    let text = String::from_utf8_lossy(line);
    let text = text.trim();
    let cut: String = text.chars().take(QUOTE).collect();
    let more = if cut.len() < text.len() { "..." } else { "" };
    format!("line {n}: {cut}{more}")
}

/// The text as tobj should see it: no byte order mark, every line end a `\n` (or `\r\n`), and
/// `vt u` given its default `v = 0`. Borrowed when nothing needed changing.
pub fn normalise(text: &[u8]) -> Cow<'_, [u8]> {
    let text = text.strip_prefix(b"\xef\xbb\xbf").unwrap_or(text);
    let lone_cr = text
        .iter()
        .enumerate()
        .any(|(i, &b)| b == b'\r' && text.get(i + 1) != Some(&b'\n'));
    let short_vt = numbered(text).any(|(_, l)| is_short_texcoord(l));
    if !lone_cr && !short_vt {
        return Cow::Borrowed(text);
    }
    let mut out = Vec::with_capacity(text.len() + 16);
    let mut rest = text;
    while !rest.is_empty() {
        let end = rest
            .iter()
            .position(|&b| b == b'\n' || b == b'\r')
            .unwrap_or(rest.len());
        let line = &rest[..end];
        out.extend_from_slice(line);
        if is_short_texcoord(line) {
            out.extend_from_slice(b" 0");
        }
        let skip = match (rest.get(end), rest.get(end + 1)) {
            (Some(b'\r'), Some(b'\n')) => 2,
            (Some(_), _) => 1,
            (None, _) => 0,
        };
        if skip > 0 {
            out.push(b'\n');
        }
        rest = &rest[end + skip..];
    }
    Cow::Owned(out)
}

fn words(line: &[u8]) -> impl Iterator<Item = &str> {
    std::str::from_utf8(line).unwrap_or("").split_whitespace()
}

/// `vt u` alone (one number): valid OBJ, which tobj refuses.
fn is_short_texcoord(line: &[u8]) -> bool {
    let mut w = words(line);
    w.next() == Some("vt")
        && w.next().is_some_and(|u| u.parse::<f32>().is_ok())
        && w.next().is_none()
}

/// How many `v` lines there are, and how many of them give a colour (`v x y z r g b`).
pub fn vertex_colour_counts(text: &[u8]) -> (usize, usize) {
    let mut total = 0;
    let mut coloured = 0;
    for (_, line) in numbered(text) {
        let mut w = words(line);
        if w.next() == Some("v") {
            total += 1;
            coloured += usize::from(w.count() == 6);
        }
    }
    (total, coloured)
}

/// The text with the colour fields of `v x y z r g b` lines removed (`v x y z`).
pub fn strip_vertex_colours(text: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(text.len());
    for (n, line) in numbered(text) {
        if n > 1 {
            out.push(b'\n');
        }
        let w: Vec<&str> = words(line).collect();
        if w.len() == 7 && w[0] == "v" {
            out.extend_from_slice(w[..4].join(" ").as_bytes());
        } else {
            out.extend_from_slice(line);
        }
    }
    out
}

/// The first line of `text` that tobj's `error` is about, cited as `line N: <text>`.
pub fn find(text: &[u8], error: tobj::LoadError) -> Option<String> {
    use tobj::LoadError as E;
    match error {
        E::ReadError => numbered(text)
            .find(|(_, l)| std::str::from_utf8(l).is_err())
            .map(|(n, l)| format!("{} (not UTF-8 text)", cite(n, l))),
        E::PositionParseError | E::ScalingByZeroError | E::ColorParseError => first(text, |w| {
            (w.first() == Some(&"v"))
                .then(|| bad_position(&w[1..]))
                .flatten()
        }),
        E::TexcoordParseError => first(text, |w| {
            (w.first() == Some(&"vt") && !floats(&w[1..], 2)).then_some("expected 2 numbers")
        }),
        E::NormalParseError => first(text, |w| {
            (w.first() == Some(&"vn") && !floats(&w[1..], 3)).then_some("expected 3 numbers")
        }),
        E::FaceParseError => first(text, |w| {
            (matches!(w.first(), Some(&"f") | Some(&"l"))
                && w[1..].iter().any(|r| reference(r, [0; 3]).is_none()))
            .then_some("expected vertex references v, v/t, v//n or v/t/n")
        }),
        E::MaterialParseError => first(text, |w| {
            (w.first() == Some(&"usemtl") && w.len() == 1).then_some("usemtl without a name")
        }),
        E::FaceVertexOutOfBounds => out_of_range(text, 0),
        E::FaceTexCoordOutOfBounds => out_of_range(text, 1),
        E::FaceNormalOutOfBounds => out_of_range(text, 2),
        _ => None,
    }
}

/// The first line for which `why` (given its words) says what is wrong.
fn first(text: &[u8], why: impl Fn(&[&str]) -> Option<&'static str>) -> Option<String> {
    numbered(text).find_map(|(n, l)| {
        let w: Vec<&str> = words(l).collect();
        why(&w).map(|reason| format!("{} ({reason})", cite(n, l)))
    })
}

/// `n` leading fields that parse as tobj's floats.
fn floats(fields: &[&str], n: usize) -> bool {
    fields.len() >= n && fields[..n].iter().all(|f| f.parse::<f32>().is_ok())
}

/// What tobj refuses in the fields of a `v` line: `x y z`, then nothing, `w != 0`, or `r g b`.
fn bad_position(fields: &[&str]) -> Option<&'static str> {
    if !floats(fields, 3) {
        return Some("expected 3 numbers");
    }
    match fields.len() {
        3 | 6 => None,
        4 => match fields[3].parse::<f32>() {
            Ok(0.0) => Some("w is 0"),
            Ok(_) => None,
            Err(_) => Some("w is not a number"),
        },
        _ => Some("expected x y z, x y z w or x y z r g b"),
    }
}

/// A face reference `v[/t[/n]]` resolved as tobj does, given the counts of `v`, `vt` and `vn`
/// so far: 1-based, negative counts back from the end, an empty field missing (`usize::MAX`).
fn reference(r: &str, counts: [usize; 3]) -> Option<[usize; 3]> {
    let mut out = [usize::MAX; 3];
    for (k, field) in r.split('/').enumerate() {
        if field.is_empty() {
            continue;
        }
        let x: isize = field.parse().ok()?;
        let slot = out.get_mut(k)?;
        *slot = if x < 0 {
            (counts[k] as isize).wrapping_add(x) as usize
        } else {
            x.wrapping_sub(1) as usize
        };
    }
    Some(out)
}

/// The first face (3 or more references; tobj drops points and lines) whose index of `kind`
/// (0 = v, 1 = vt, 2 = vn) is out of range. tobj checks the indices when an object ends, so a
/// face may use a vertex defined after it: an index past the file's total is looked for first,
/// then one past the count at its own line.
fn out_of_range(text: &[u8], kind: usize) -> Option<String> {
    let mut totals = [0usize; 3];
    for (_, l) in numbered(text) {
        match words(l).next() {
            Some("v") => totals[0] += 1,
            Some("vt") => totals[1] += 1,
            Some("vn") => totals[2] += 1,
            _ => {}
        }
    }
    let names = ["vertex", "texture coordinate", "normal"];
    for strict in [false, true] {
        let mut counts = [0usize; 3];
        for (n, l) in numbered(text) {
            let w: Vec<&str> = words(l).collect();
            match w.first() {
                Some(&"v") => counts[0] += 1,
                Some(&"vt") => counts[1] += 1,
                Some(&"vn") => counts[2] += 1,
                Some(&"f") if w.len() >= 4 => {
                    let limit = if strict { counts[kind] } else { totals[kind] };
                    let bad = w[1..]
                        .iter()
                        .filter_map(|r| reference(r, counts))
                        .find(|i| {
                            // tobj only checks a texture coordinate or normal when the file has some.
                            let i = i[kind];
                            (kind == 0 || (totals[kind] > 0 && i != usize::MAX)) && i >= limit
                        });
                    if bad.is_some() {
                        return Some(format!(
                            "{} (a {} index past the {limit} defined {})",
                            cite(n, l),
                            names[kind],
                            if strict { "before it" } else { "in the file" }
                        ));
                    }
                }
                _ => {}
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use tobj::LoadError as E;

    #[test]
    fn finds_the_line_of_each_error_kind() {
        let text = b"# c\nv 0 0 0\nv 1 0 x\nf 1 2 3\n";
        let got = find(text, E::PositionParseError).unwrap();
        assert!(got.starts_with("line 3: v 1 0 x"), "{got}");
        let text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n";
        let got = find(text, E::FaceVertexOutOfBounds).unwrap();
        assert!(got.starts_with("line 5: f 1 2 9"), "{got}");
        let got = find(b"v 0 0 0\nf 1 2 -9\n", E::FaceVertexOutOfBounds).unwrap();
        assert!(got.starts_with("line 2:"), "{got}");
        let got = find(b"v 0 0 0\nf 1 2 3 x\n", E::FaceParseError).unwrap();
        assert!(got.starts_with("line 2:"), "{got}");
        let got = find(
            b"vt 0 0\nvt 0 0\nv 0 0 0\nf 1/1 1/2 1/3\n",
            E::FaceTexCoordOutOfBounds,
        );
        assert!(got.unwrap().starts_with("line 4:"));
        let got = find(b"ok\n\xff\xfe\n", E::ReadError).unwrap();
        assert!(got.starts_with("line 2:") && got.contains("UTF-8"), "{got}");
        let got = find(b"v 0 0 0 0\n", E::ScalingByZeroError).unwrap();
        assert!(got.contains("w is 0"), "{got}");
    }

    #[test]
    fn normalise_repairs_valid_spellings_tobj_refuses() {
        assert!(matches!(normalise(b"v 0 0 0\n"), Cow::Borrowed(_)));
        assert_eq!(&*normalise(b"\xef\xbb\xbfv 0 0 0\n"), b"v 0 0 0\n");
        assert_eq!(
            &*normalise(b"v 0 0 0\rv 1 0 0\r\nvt 0.5\r"),
            b"v 0 0 0\nv 1 0 0\nvt 0.5 0\n"
        );
    }

    #[test]
    fn vertex_colours_counted_and_stripped() {
        let text = b"v 0 0 0 1 0 0\nv 1 0 0\nf 1 2 2\n";
        assert_eq!(vertex_colour_counts(text), (2, 1));
        assert_eq!(strip_vertex_colours(text), b"v 0 0 0\nv 1 0 0\nf 1 2 2\n");
    }
}
