# Scout developer commands. `just` lists them; CI runs `.ci/run` (= `just ci`).

default:
    @just --list

# fmt check, clippy with warnings as errors, every test
check:
    cargo fmt --all --check
    cargo clippy --workspace --all-targets -- -D warnings
    cargo test --workspace

# every test; fixtures in ../shared/fixtures are skipped when absent
test *ARGS:
    cargo test --workspace {{ARGS}}

# the whole stack in the simulated world, e.g. `just sim --headless --speed 0`
sim *ARGS:
    cargo run --release -- sim {{ARGS}}

# benchmarks: the divan micro-benchmarks of every crate, then the BARN navigation benchmark
bench *ARGS:
    cargo bench --workspace
    cargo run --release -- bench barn {{ARGS}}

# format everything
fmt:
    cargo fmt --all

# rewrite config/scout.toml from the code (after adding or documenting a key)
config:
    cargo run --quiet -- config show --commented --defaults > config/scout.toml

# the full CI gate: fmt, clippy, no_std link, tests (fixtures required), BARN gate, smoke, fuzz, browser
ci *STAGES:
    .ci/run {{STAGES}}
