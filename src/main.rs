//! The `evshutter` command line: parses arguments and dispatches to the library.
mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
