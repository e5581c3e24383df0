//! The line input of `fk` and `coupling`: one value per line of stdin, blank lines and
//! `#` comments skipped, each line bounded in length and checked to be UTF-8.

use std::io::BufRead;

/// Longest input line (bytes, without its newline). A joint vector is ten numbers,
/// under 300 bytes even at full precision with spaces; 64 KiB leaves room for any
/// spacing or comment while bounding what one line (a binary file piped in by mistake,
/// a stream without newlines) can make `fk` hold in memory.
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// One line of input: its bytes, or that it was longer than [`MAX_LINE_BYTES`] (its
/// bytes were read past, not kept).
enum Line {
    Bytes,
    TooLong,
}

/// Reads the next line into `buf` (without the newline), keeping at most
/// [`MAX_LINE_BYTES`]. `None` at the end of the input.
fn next_line(input: &mut impl BufRead, buf: &mut Vec<u8>) -> std::io::Result<Option<Line>> {
    buf.clear();
    let (mut any, mut too_long) = (false, false);
    loop {
        let avail = match input.fill_buf() {
            Ok(a) => a,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if avail.is_empty() {
            return Ok(match (any, too_long) {
                (false, _) => None,
                (true, true) => Some(Line::TooLong),
                (true, false) => Some(Line::Bytes),
            });
        }
        any = true;
        let (chunk, used, end) = match avail.iter().position(|c| *c == b'\n') {
            Some(p) => (&avail[..p], p + 1, true),
            None => (avail, avail.len(), false),
        };
        if !too_long {
            if buf.len() + chunk.len() > MAX_LINE_BYTES {
                too_long = true;
                buf.clear();
            } else {
                buf.extend_from_slice(chunk);
            }
        }
        input.consume(used);
        if end {
            return Ok(Some(if too_long { Line::TooLong } else { Line::Bytes }));
        }
    }
}

/// Calls `each` with the number (from 1, counting every line) and the trimmed text of
/// every non-empty, non-`#` line of `input`, or with why the line is refused: longer than
/// [`MAX_LINE_BYTES`] (the message ends with `too_long_note`) or not UTF-8. Stops at the
/// first error of the input or of `each`.
pub(crate) fn for_each_line<E: From<std::io::Error>>(
    mut input: impl BufRead,
    too_long_note: &str,
    mut each: impl FnMut(usize, Result<&str, String>) -> Result<(), E>,
) -> Result<(), E> {
    let mut buf = Vec::new();
    let mut n = 0;
    while let Some(line) = next_line(&mut input, &mut buf)? {
        n += 1;
        let text = match line {
            Line::TooLong => Err(format!(
                "longer than {MAX_LINE_BYTES} bytes; skipped{too_long_note}"
            )),
            Line::Bytes => {
                let bytes = buf.trim_ascii();
                if bytes.is_empty() || bytes.starts_with(b"#") {
                    continue;
                }
                std::str::from_utf8(bytes).map_err(|e| {
                    format!(
                        "not UTF-8 text (invalid byte at column {})",
                        e.valid_up_to() + 1
                    )
                })
            }
        };
        each(n, text)?;
    }
    Ok(())
}
