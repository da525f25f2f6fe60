//! The command line: `granpack run|check|restart|collide|analyse ...` (see [`USAGE`]).
//!
//! Parsing only; the work is in [`crate::runner`]. Every mistake is one line and exit 2.

use crate::error::{Error, Result};

pub const USAGE: &str = "usage:
  granpack run CONFIG.toml [--out DIR] [--overwrite] [--set key.path=value ...]
  granpack check CONFIG.toml [--set key.path=value ...]
  granpack restart CHECKPOINT.h5 [--out DIR] [--overwrite] [--set run.max_steps=N ...]
  granpack collide CONFIG.toml [--speed V] [--angle DEG] [--spin W] [--wall] [--diameter D]
                   [--max-steps N] [--trace FILE.csv [--overwrite]] [--set key.path=value ...]
  granpack analyse CONFIG.toml PARTICLES [--set key.path=value ...]
  granpack --version

  run     settle the scene; writes DIR/final.h5 and DIR/stats.json (DIR defaults to out/<config name>)
  check   validate the scene and print the quantities to know before a long run
  restart continue a run from one of its checkpoints, on any number of ranks
  analyse measure a bed (final.h5, a checkpoint, or a LIGGGHTS/LAMMPS text dump with
          columns id radius x y z) in the box of CONFIG with its [analysis] settings;
          prints JSON
  collide one two-body impact with the scene's material, model and dt; prints JSON
          (speed in m/s, default 0.1; angle from the normal in degrees; spin of sphere 1
          about y in rad/s; --wall: against the floor; diameter default the mean)
exit codes: 0 success; 1 the run failed (earlier results and the previous checkpoint
  are kept); 2 bad input (refused before any file is touched); 75 stopped by SIGTERM or
  SIGUSR1 after writing a checkpoint: continue with `granpack restart DIR/latest.h5`
  (under mpirun, mpirun may report its own code: DIR/latest.h5 names the checkpoint)";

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
    Analyse {
        config: String,
        particles: String,
        sets: Vec<String>,
    },
    Collide {
        config: String,
        sets: Vec<String>,
        impact: CollideArgs,
    },
    Help,
    Version,
}

/// Options of `granpack collide` (see [`crate::collide`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CollideArgs {
    pub speed: Option<f64>,
    pub angle_deg: Option<f64>,
    pub spin: Option<f64>,
    pub wall: bool,
    pub diameter: Option<f64>,
    pub max_steps: Option<u64>,
    pub trace: Option<String>,
    /// `--overwrite`: the trace may replace an existing file.
    pub overwrite: bool,
}

fn number<T: std::str::FromStr>(opt: &str, v: Option<&String>) -> Result<T> {
    let v = v.ok_or_else(|| Error::input(format!("{opt} needs a value")))?;
    if v.starts_with("--") {
        return Err(Error::input(format!(
            "{opt} needs a value, got the option `{v}`"
        )));
    }
    v.parse()
        .map_err(|_| Error::input(format!("{opt}: `{v}` is not a valid number")))
}

/// The value of an option that names a file or folder (`--out`, `--trace`): present, and
/// not another option (`--out --overwrite` would make a folder named `--overwrite`).
fn path_value(opt: &str, what: &str, v: Option<&String>) -> Result<String> {
    match v {
        None => Err(Error::input(format!("{opt} needs {what}"))),
        Some(v) if v.starts_with('-') => Err(Error::input(format!(
            "{opt} needs {what}, got the option `{v}` (a name that starts with - is written ./{v})"
        ))),
        Some(v) => Ok(v.clone()),
    }
}

pub fn parse(args: &[String]) -> Result<Command> {
    let mut it = args.iter();
    let cmd = match it.next().map(|s| s.as_str()) {
        None => {
            return Err(Error::input(
                "no command given (allowed: run, check, restart, collide, analyse; see granpack --help)",
            ))
        }
        Some("-h") | Some("--help") | Some("help") => return Ok(Command::Help),
        Some("-V") | Some("--version") => return Ok(Command::Version),
        Some(c) => c.to_string(),
    };
    if !["run", "check", "restart", "collide", "analyse"].contains(&cmd.as_str()) {
        return Err(Error::input(format!(
            "unknown command `{cmd}` (allowed: run, check, restart, collide, analyse; see granpack --help)"
        )));
    }
    let words = Words::read(&cmd, it)?;
    command(&cmd, words)
}

/// What follows a command on the line, sorted.
struct Words {
    config: Option<String>,
    /// `analyse`'s particle file.
    particles: Option<String>,
    out: Option<String>,
    overwrite: bool,
    sets: Vec<String>,
    impact: CollideArgs,
}

impl Words {
    /// The options and arguments of `cmd`, each checked against what `cmd` takes.
    fn read<'a>(cmd: &str, mut it: impl Iterator<Item = &'a String>) -> Result<Words> {
        let analyse = cmd == "analyse";
        let mut w = Words {
            config: None,
            particles: None,
            out: None,
            overwrite: false,
            sets: Vec::new(),
            impact: CollideArgs::default(),
        };
        let writes = cmd == "run" || cmd == "restart";
        let collide = cmd == "collide";
        while let Some(a) = it.next() {
            match a.as_str() {
                "--set" => w.sets.push(
                    it.next()
                        .ok_or_else(|| Error::input("--set needs key.path=value"))?
                        .clone(),
                ),
                "--out" if writes => w.out = Some(path_value("--out", "a folder", it.next())?),
                "--overwrite" if writes => w.overwrite = true,
                "--overwrite" if collide => w.impact.overwrite = true,
                "--speed" if collide => w.impact.speed = Some(number("--speed", it.next())?),
                "--angle" if collide => w.impact.angle_deg = Some(number("--angle", it.next())?),
                "--spin" if collide => w.impact.spin = Some(number("--spin", it.next())?),
                "--diameter" if collide => {
                    w.impact.diameter = Some(number("--diameter", it.next())?)
                }
                "--max-steps" if collide => {
                    w.impact.max_steps = Some(number("--max-steps", it.next())?)
                }
                "--wall" if collide => w.impact.wall = true,
                "--trace" if collide => {
                    w.impact.trace = Some(path_value("--trace", "a file", it.next())?)
                }
                s if s.starts_with("--set=") => w.sets.push(s["--set=".len()..].to_string()),
                s if s.starts_with('-') => {
                    return Err(Error::input(format!(
                        "unknown option `{s}` for `{cmd}` (see granpack --help)"
                    )))
                }
                s if analyse && w.config.is_some() && w.particles.is_none() => {
                    w.particles = Some(s.to_string())
                }
                s => {
                    if w.config.is_some() {
                        return Err(Error::input(format!(
                            "unexpected argument `{s}`: one config file only"
                        )));
                    }
                    w.config = Some(s.to_string())
                }
            }
        }
        Ok(w)
    }
}

/// The command `cmd` with its words.
fn command(cmd: &str, w: Words) -> Result<Command> {
    let Words {
        config,
        particles,
        out,
        overwrite,
        sets,
        impact,
    } = w;
    let (analyse, collide) = (cmd == "analyse", cmd == "collide");
    let what = if cmd == "restart" {
        "a checkpoint file"
    } else {
        "a config file"
    };
    let config = config
        .ok_or_else(|| Error::input(format!("`{cmd}` needs {what} (see granpack --help)")))?;
    Ok(if analyse {
        Command::Analyse {
            config,
            particles: particles.ok_or_else(|| {
                Error::input(
                    "`analyse` needs a particle file after the config (see granpack --help)",
                )
            })?,
            sets,
        }
    } else if collide {
        Command::Collide {
            config,
            sets,
            impact,
        }
    } else if cmd == "restart" {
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
