use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = mobipulator::cli::Cli::parse();
    match mobipulator::cli::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
