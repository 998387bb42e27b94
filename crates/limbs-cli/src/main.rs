//! `limbs`: the command line of the limbs project ([`limbs_cli::main_with_args`]).

#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    limbs_cli::quiet_on_closed_pipe();
    let code = limbs_cli::main_with_args(std::env::args_os(), &limbs_cli::Shipped::default());
    std::process::exit(code);
}
