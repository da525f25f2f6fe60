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
    crate::files::input::regular_file(path, "size table", Some(MAX_TABLE_BYTES))?;
    let shown = path.display();
    let mut records = crate::files::csv::records(path, "size table")?;
    let Some(first) = records.next() else {
        return Err(Error::input(format!(
            "{shown}: size table: no header and no rows (expected a header such as `diameter_um,percent`, then rows `d,fraction`)"
        )));
    };
    let (header_line, header) = first?;
    let (d_unit, f_unit) = units(&header).ok_or_else(|| {
        Error::input(format!(
            "{shown}:{header_line}: size table header `{}`: expected two columns, `diameter_m` or `diameter_um`, then `fraction` or `percent` (e.g. diameter_um,percent)",
            header.join(",")
        ))
    })?;
    let mut rows = Vec::new();
    let mut at = Vec::new();
    for record in records {
        let (line, fields) = record?;
        let bad = |what: String| Error::input(format!("{shown}:{line}: size table: {what}"));
        if rows.len() == MAX_ROWS {
            return Err(bad(format!("more than {MAX_ROWS} rows")));
        }
        let [d, f] = fields.as_slice() else {
            return Err(bad(format!(
                "row `{}`: expected two numbers separated by a comma (diameter, fraction), got {} fields",
                fields.join(","),
                fields.len()
            )));
        };
        let mut row = [0.0; 2];
        for (x, field) in row.iter_mut().zip([d, f]) {
            *x = crate::files::csv::number(field).map_err(bad)?;
            if !x.is_finite() {
                return Err(bad(format!("`{field}` is not a finite number")));
            }
        }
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
fn units(header: &[String]) -> Option<(f64, f64)> {
    let [d, f] = header else {
        return None;
    };
    let d = match d.as_str() {
        "diameter_m" => 1.0,
        "diameter_um" => 1e-6,
        _ => return None,
    };
    let f = match f.as_str() {
        "fraction" => 1.0,
        "percent" => 1e-2,
        _ => return None,
    };
    Some((d, f))
}
