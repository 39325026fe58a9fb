//! Arbiter benchmarks (filled in below).
fn main() {
    divan::main();
}
