//! `brakeblend`: the command-line program. Everything it does is in the library's
//! [`brakeblend::cli`] module (behind the `cli` feature).

fn main() -> std::process::ExitCode {
    brakeblend::cli::main()
}
