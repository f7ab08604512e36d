//! `cli::check_args` on any command line must accept it or return an error, never panic: it
//! parses the arguments (clap) and builds the vehicle, job, settings and strategy specs the
//! command would run with, through the same validation as the program, without running.
//! The input is the argument list, one argument per line, after the program name. Arguments
//! naming a path outside the working folder (any `/`) are skipped: reading `/dev/stdin` would
//! block the fuzzer as it blocks the program, and the file parsers have targets of their own.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if text.contains('/') {
        return;
    }
    let args = std::iter::once("brakeblend").chain(text.split('\n'));
    let _ = brakeblend::cli::check_args(args);
});
