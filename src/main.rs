//! `granpack`: MPI start-up, logging, error reporting and exit codes around [`granpack::runner`].

use granpack::cli::{self, Command};
use granpack::parallel::Comm;
use granpack::runner;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    avoid_lockedfile_component();
    let code = {
        let Some(universe) = mpi::initialize() else {
            eprintln!("granpack: MPI could not be initialised");
            std::process::exit(1);
        };
        let comm = Comm::new(universe.world());
        init_logging(comm.rank);
        let result = cli::parse(&args).and_then(|cmd| match cmd {
            Command::Help => root_prints(&comm, &format!("{}\n", cli::USAGE)),
            Command::Version => {
                root_prints(&comm, &format!("granpack {}\n", env!("CARGO_PKG_VERSION")))
            }
            Command::Check { config, sets } => runner::check(&comm, &config, &sets),
            Command::Analyse {
                config,
                particles,
                sets,
            } => runner::analyse(&comm, &config, &particles, &sets),
            Command::Collide {
                config,
                sets,
                impact,
            } => runner::collide(&comm, &config, &sets, &impact),
            Command::Run {
                config,
                out,
                overwrite,
                sets,
            } => runner::run(&comm, &config, out.as_deref(), overwrite, &sets),
            Command::Restart {
                checkpoint,
                out,
                overwrite,
                sets,
            } => runner::restart(&comm, &checkpoint, out.as_deref(), overwrite, &sets),
        });
        match result {
            Ok(()) => 0,
            Err(e) => {
                if comm.is_root() {
                    // One line, whatever a library put into the message.
                    let line = e.to_string().replace(['\n', '\r'], " ");
                    match e {
                        granpack::error::Error::Stopped(_) => {
                            granpack::error::print_line(&format!("granpack: stopped: {line}"))
                        }
                        _ => granpack::error::print_line(&format!("granpack: error: {line}")),
                    }
                }
                if granpack::files::space::hdf5_unusable() {
                    // HDF5 holds a file it cannot close; MPI_Finalize would crash in it.
                    use std::io::Write;
                    let _ = std::io::stdout().flush();
                    let _ = std::io::stderr().flush();
                    // SAFETY: _exit takes no pointers and ends the process at once.
                    unsafe { libc::_exit(e.exit_code()) };
                }
                e.exit_code()
            }
        }
        // `universe` drops here: MPI_Finalize on every rank, also on errors.
    };
    std::process::exit(code);
}

/// OpenMPI queries every `sharedfp` component at each MPI_File_open (HDF5 opens every
/// file so, though granpack never uses a shared file pointer), and `lockedfile` formats
/// the file's path into a fixed-size buffer: a results folder of about 216 characters or
/// more aborts the process at its first checkpoint ("buffer overflow detected", after
/// every step). The component is left out unless the user chose the components (read
/// by MPI_Init from the environment, so set before it).
fn avoid_lockedfile_component() {
    const KEY: &str = "OMPI_MCA_sharedfp";
    if std::env::var_os(KEY).is_none() {
        std::env::set_var(KEY, "^lockedfile");
    }
}

/// Rank 0 prints `text` on stdout; every rank learns whether it could.
fn root_prints(comm: &Comm, text: &str) -> granpack::error::Result<()> {
    comm.agree(if comm.is_root() {
        granpack::io::print_stdout(text)
    } else {
        Ok(())
    })
}

fn init_logging(rank: i32) {
    let default = if rank == 0 { "info" } else { "warn" };
    let mut b =
        env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(default));
    if rank != 0 {
        // Other ranks report problems only; progress is rank 0's job.
        b.filter_level(log::LevelFilter::Warn);
    }
    b.format_timestamp_secs().init();
}
