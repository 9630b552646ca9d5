//! The `fwav` binary: see `fwav --help` and the crate docs.

fn main() -> std::process::ExitCode {
    fwav::cli::main()
}
