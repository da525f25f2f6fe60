//! Comma-separated text as granpack reads it (a size table, a bed): read line by line,
//! lines starting with `#` and empty lines skipped, fields split at commas and trimmed,
//! each record with its line number (from 1) for messages.

use crate::error::{Error, Result};
use std::io::BufRead;
use std::path::Path;

/// The records of the text file at `path` (`what` names it in messages).
pub fn records<'a>(
    path: &'a Path,
    what: &'a str,
) -> Result<impl Iterator<Item = Result<(usize, Vec<String>)>> + 'a> {
    let cannot = move |line: Option<usize>, e: std::io::Error| {
        let at = line.map_or(String::new(), |l| format!(":{l}"));
        Error::input(format!("{}{at}: cannot read {what}: {e}", path.display()))
    };
    let file = std::fs::File::open(path).map_err(|e| cannot(None, e))?;
    Ok(std::io::BufReader::new(file)
        .lines()
        .enumerate()
        .filter_map(move |(k, l)| match l {
            Err(e) => Some(Err(cannot(Some(k + 1), e))),
            Ok(l) => {
                let t = l.trim();
                (!t.is_empty() && !t.starts_with('#'))
                    .then(|| Ok((k + 1, t.split(',').map(|f| f.trim().to_string()).collect())))
            }
        }))
}

/// A field as a number, or what is wrong with it.
pub fn number(field: &str) -> std::result::Result<f64, String> {
    field
        .parse::<f64>()
        .map_err(|_| format!("`{field}` is not a number"))
}
