//! `tibiafmu`: the command line (see `cli/` for the commands).

mod cli;

use clap::Parser;

fn main() {
    // Die quietly like other Unix tools when stdout is a closed pipe (`| head`).
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    if let Err(e) = cli::run(cli::Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
