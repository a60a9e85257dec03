use std::process::ExitCode;

use clap::Parser;

/// The message of a panic that `println!` raised because standard output failed, if it is one.
fn stdout_failure(payload: &(dyn std::any::Any + Send)) -> Option<String> {
    let msg = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())?;
    msg.starts_with("failed printing to stdout").then_some(msg)
}

/// Whether an error chain ends in a closed pipe.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// An error and its causes as one line, `outer: cause: …`, leaving out a cause whose text the
/// line already holds (an error that prints its source in its own message, as most here do).
fn error_text(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// Ends the way a writer into a closed pipe ends by default (SIGPIPE), now that the work is done.
fn end_by_sigpipe() {
    #[cfg(unix)]
    // SAFETY: restoring the default action of SIGPIPE and raising it in this thread; no handler runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        libc::raise(libc::SIGPIPE);
    }
}

fn main() -> ExitCode {
    // Standard output may fail (a closed pipe, a full device). The commands write through
    // `cli::say`, which reports it; a `println!` that fails panics instead, which is caught below
    // and reported the same way, without the panic message.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if stdout_failure(info.payload()).is_none() {
            default_hook(info);
        }
    }));
    let cli = mobipulator::cli::Cli::parse();
    let (code, broken) = match std::panic::catch_unwind(|| mobipulator::cli::run(cli)) {
        Ok(Ok(code)) => (code, false),
        Ok(Err(e)) if is_broken_pipe(&e) => (ExitCode::SUCCESS, true),
        Ok(Err(e)) => {
            eprintln!("error: {}", error_text(&e));
            (ExitCode::from(2), false)
        }
        Err(p) => match stdout_failure(p.as_ref()) {
            Some(msg) if msg.contains("Broken pipe") => (ExitCode::SUCCESS, true),
            Some(msg) => {
                eprintln!("error: writing to standard output: {msg}");
                (ExitCode::from(2), false)
            }
            None => std::panic::resume_unwind(p),
        },
    };
    if broken || mobipulator::cli::stdout_closed() {
        end_by_sigpipe();
    }
    code
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_the_message_already_holds_is_printed_once() {
        let io = std::io::Error::new(std::io::ErrorKind::PermissionDenied, "denied (os error 13)");
        let e = anyhow::Error::from(io).context("creating folder 'x': denied (os error 13)");
        assert_eq!(error_text(&e), "creating folder 'x': denied (os error 13)");
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::from(io).context("reading 'y'");
        assert_eq!(error_text(&e), "reading 'y': no such file");
    }
}
