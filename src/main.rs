fn main() {
    let result = ptverify::cli::run();
    // The implausible inputs the run met (`io::ranges`), once each.
    for w in ptverify::io::ranges::take_warnings() {
        eprintln!("warning: {w}");
    }
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
