//! The error type of granpack and its mapping to exit codes.
//!
//! Every user-facing failure is one line. `Input` errors (bad config, bad command
//! line, bad file) exit with 2; `Run` errors (a simulation that went wrong) exit with 1.

use std::fmt;

/// What went wrong, and whose fault it is.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// The user's input is wrong: config file, command line, override.
    Input(String),
    /// The run itself failed: non-finite values, lost particles, I/O during the run.
    Run(String),
    /// The run was stopped by a signal (SIGTERM, SIGUSR1) after writing a checkpoint.
    Stopped(String),
}

impl Error {
    pub fn input(msg: impl Into<String>) -> Self {
        Error::Input(msg.into())
    }
    pub fn run(msg: impl Into<String>) -> Self {
        Error::Run(msg.into())
    }
    /// The error as bytes (a kind byte, then the message), to send to other ranks.
    pub fn to_wire(&self) -> Vec<u8> {
        let (kind, msg) = match self {
            Error::Input(m) => (b'I', m),
            Error::Run(m) => (b'R', m),
            Error::Stopped(m) => (b'S', m),
        };
        let mut out = vec![kind];
        out.extend_from_slice(msg.as_bytes());
        out
    }

    /// The inverse of [`Error::to_wire`].
    pub fn from_wire(bytes: &[u8]) -> Error {
        let msg = String::from_utf8_lossy(bytes.get(1..).unwrap_or_default()).into_owned();
        match bytes.first() {
            Some(b'I') => Error::Input(msg),
            Some(b'S') => Error::Stopped(msg),
            _ => Error::Run(msg),
        }
    }

    /// The process exit code for this error (documented in README and docs/formats.md).
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            Error::Run(_) => 1,
            Error::Stopped(_) => STOPPED_EXIT_CODE,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Input(m) | Error::Run(m) | Error::Stopped(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;

/// Exit code after SIGTERM/SIGUSR1: the step finished and a checkpoint was written
/// (75 = EX_TEMPFAIL, "try again": restart from the checkpoint).
pub const STOPPED_EXIT_CODE: i32 = 75;

/// A number as messages show it: the shortest text that reads back as the same value,
/// in exponent form outside 1e-4 to 1e16 (`{}` alone spells 1e308 with 309 digits and
/// 5e-324 with 324 decimals).
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e16).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Print `line` and a newline to stderr in one write: under `mpirun` a line written in
/// pieces can be split by the launcher's own messages (a rank that exits with an error
/// makes OpenMPI print a banner), and the user would get half a line.
pub fn print_line(line: &str) {
    use std::io::Write;
    let _ = std::io::stderr().write_all(format!("{line}\n").as_bytes());
}
