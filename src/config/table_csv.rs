//! A measured size table read from a CSV file (`particles.table_file`) into the config's
//! own rows (`particles.table`, in metres and fractions), so that the effective config a
//! run stores, and a restart reads, carries the table and needs no file.
//!
//! The file: lines starting with `#` and empty lines are skipped; the first other line is
//! the header, which names the units: `diameter_m` or `diameter_um`, then `fraction` or
//! `percent`; then one row per line, two numbers separated by a comma. Every row is
//! checked as a table's rows are ([`super::size_table::check_rows`]), each error naming
//! the file and its line.

use super::size_table::{check_rows, MAX_ROWS};
use crate::error::{Error, Result};
use std::path::Path;

/// Largest table file: [`MAX_ROWS`] rows of a few tens of bytes, with comments.
const MAX_TABLE_BYTES: u64 = 16 << 20;

/// `particles.table_fraction`: whether the rows are cumulative (`cumulative`) or per class
/// (`class`); `source` names the config in the message.
pub fn cumulative(source: &str, v: &str) -> Result<bool> {
    match v {
        "cumulative" => Ok(true),
        "class" => Ok(false),
        other => Err(Error::input(format!(
            "{source}: particles.table_fraction: unknown `{other}` (allowed: cumulative, class)"
        ))),
    }
}

/// The rows of the table in `path`, in metres and fractions, checked.
pub fn read(path: &Path, cumulative: bool) -> Result<Vec<[f64; 2]>> {
    let text = crate::files::input::read_text(path, "size table", MAX_TABLE_BYTES)?;
    let shown = path.display();
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((header_line, header)) = lines.next() else {
        return Err(Error::input(format!(
            "{shown}: size table: no header and no rows (expected a header such as `diameter_um,percent`, then rows `d,fraction`)"
        )));
    };
    let (d_unit, f_unit) = units(header).ok_or_else(|| {
        Error::input(format!(
            "{shown}:{header_line}: size table header `{header}`: expected two columns, `diameter_m` or `diameter_um`, then `fraction` or `percent` (e.g. diameter_um,percent)"
        ))
    })?;
    let mut rows = Vec::new();
    let mut at = Vec::new();
    for (line, l) in lines {
        if rows.len() == MAX_ROWS {
            return Err(Error::input(format!(
                "{shown}:{line}: size table: more than {MAX_ROWS} rows"
            )));
        }
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        let row = match fields.as_slice() {
            [d, f] => [number(d, &shown, line)?, number(f, &shown, line)?],
            _ => {
                return Err(Error::input(format!(
                    "{shown}:{line}: size table row `{l}`: expected two numbers separated by a comma (diameter, fraction), got {} fields",
                    fields.len()
                )))
            }
        };
        rows.push([row[0] * d_unit, row[1] * f_unit]);
        at.push(line);
    }
    check_rows(&rows, cumulative).map_err(|(k, msg)| {
        let line = at.get(k).copied().unwrap_or(header_line);
        Error::input(format!("{shown}:{line}: size table: {msg}"))
    })?;
    Ok(rows)
}

/// The factors to metres and to fractions that a header names.
fn units(header: &str) -> Option<(f64, f64)> {
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let [d, f] = cols.as_slice() else {
        return None;
    };
    let d = match *d {
        "diameter_m" => 1.0,
        "diameter_um" => 1e-6,
        _ => return None,
    };
    let f = match *f {
        "fraction" => 1.0,
        "percent" => 1e-2,
        _ => return None,
    };
    Some((d, f))
}

fn number(field: &str, file: &std::path::Display, line: usize) -> Result<f64> {
    match field.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err(Error::input(format!(
            "{file}:{line}: size table: `{field}` is not a finite number"
        ))),
        Err(_) => Err(Error::input(format!(
            "{file}:{line}: size table: `{field}` is not a number"
        ))),
    }
}
