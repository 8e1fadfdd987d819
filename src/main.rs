//! The `evshutter` command line: parses arguments and dispatches to the library.
mod cli;

/// mimalloc keeps freed large buffers for reuse: the network allocates and frees tens of MB per
/// layer, which glibc hands back to the kernel and page-faults in again (a 970×625 forward pass
/// ran 1.5–2× slower).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cli::run()
}
