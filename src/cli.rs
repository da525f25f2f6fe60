//! The command line: `granpack run|check CONFIG [--out DIR] [--overwrite] [--set k=v ...]`.
//!
//! Parsing only; the work is in [`crate::runner`]. Every mistake is one line and exit 2.

use crate::error::{Error, Result};

pub const USAGE: &str = "usage:
  granpack run CONFIG.toml [--out DIR] [--overwrite] [--set key.path=value ...]
  granpack check CONFIG.toml [--set key.path=value ...]
  granpack --version

  run     settle the scene; writes DIR/final.h5 and DIR/stats.json (DIR defaults to out/<config name>)
  check   validate the scene and print the quantities to know before a long run
exit codes: 0 success, 1 the run failed, 2 bad input";

#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    Run {
        config: String,
        out: Option<String>,
        overwrite: bool,
        sets: Vec<String>,
    },
    Check {
        config: String,
        sets: Vec<String>,
    },
    Restart {
        checkpoint: String,
        out: Option<String>,
        overwrite: bool,
        sets: Vec<String>,
    },
    Help,
    Version,
}

pub fn parse(args: &[String]) -> Result<Command> {
    let mut it = args.iter();
    let cmd = match it.next().map(|s| s.as_str()) {
        None | Some("-h") | Some("--help") | Some("help") => return Ok(Command::Help),
        Some("-V") | Some("--version") => return Ok(Command::Version),
        Some(c) => c.to_string(),
    };
    if cmd != "run" && cmd != "check" && cmd != "restart" {
        return Err(Error::input(format!(
            "unknown command `{cmd}` (allowed: run, check, restart; see granpack --help)"
        )));
    }
    let writes = cmd != "check";
    let mut config = None;
    let mut out = None;
    let mut overwrite = false;
    let mut sets = Vec::new();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--set" => sets.push(
                it.next()
                    .ok_or_else(|| Error::input("--set needs key.path=value"))?
                    .clone(),
            ),
            "--out" if writes => {
                out = Some(
                    it.next()
                        .ok_or_else(|| Error::input("--out needs a folder"))?
                        .clone(),
                )
            }
            "--overwrite" if writes => overwrite = true,
            s if s.starts_with("--set=") => sets.push(s["--set=".len()..].to_string()),
            s if s.starts_with('-') => {
                return Err(Error::input(format!(
                    "unknown option `{s}` for `{cmd}` (see granpack --help)"
                )))
            }
            s => {
                if config.is_some() {
                    return Err(Error::input(format!(
                        "unexpected argument `{s}`: one config file only"
                    )));
                }
                config = Some(s.to_string())
            }
        }
    }
    let what = if cmd == "restart" {
        "a checkpoint file"
    } else {
        "a config file"
    };
    let config = config
        .ok_or_else(|| Error::input(format!("`{cmd}` needs {what} (see granpack --help)")))?;
    Ok(if cmd == "restart" {
        Command::Restart {
            checkpoint: config,
            out,
            overwrite,
            sets,
        }
    } else if cmd == "run" {
        Command::Run {
            config,
            out,
            overwrite,
            sets,
        }
    } else {
        Command::Check { config, sets }
    })
}
