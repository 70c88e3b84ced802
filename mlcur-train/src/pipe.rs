//! Command-line output into a closed pipe (`mlcur-train inspect m.mlcur | head`).
//!
//! Rust ignores SIGPIPE, so `println!` into a closed pipe panics with a backtrace. Restoring the
//! signal's default needs `unsafe`, which the workspace forbids; instead the panic hook ends the
//! process quietly and successfully for exactly that panic, as `cat` and ripgrep do.

/// Installs the hook; call first thing in a command-line `main`.
pub fn exit_quietly_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        // std's print macros panic with "failed printing to stdout: Broken pipe (os error 32)".
        if message.starts_with("failed printing to std") && message.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}
