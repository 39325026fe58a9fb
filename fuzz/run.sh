#!/usr/bin/env bash
# fuzz/run.sh [SECONDS]: builds every target in fuzz/fuzz_targets and runs each for SECONDS
# (default 20) with libFuzzer. Used by `.ci/run fuzz`.
#
# Works on the stable toolchain: cargo-fuzz passes nightly-only flags (-Zsanitizer=address),
# which stable rustc accepts with RUSTC_BOOTSTRAP=1. cargo-fuzz is installed when missing.
# Seeds: the real telegrams in ../shared/fixtures/sick, when that folder exists.
# A crash leaves its input in fuzz/artifacts/<target>/ and fails the script.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"

SECS=${1:-20}
[[ $SECS =~ ^[0-9]+$ ]] || { echo "usage: fuzz/run.sh [SECONDS_PER_TARGET]" >&2; exit 2; }

export RUSTC_BOOTSTRAP=1
if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "installing cargo-fuzz"
    cargo install cargo-fuzz --version 0.13.2 --locked
fi

TARGETS=()
for f in fuzz_targets/*.rs; do
    TARGETS+=("$(basename "$f" .rs)")
done

# Seed corpora from the real captures (libFuzzer keeps and grows them in corpus/<target>).
FIX=${SCOUT_FIXTURES:-../../shared/fixtures}/sick
if [[ -d $FIX ]]; then
    mkdir -p corpus/cola_a_framer corpus/lmd_scandata corpus/cola_b_framer
    i=0
    while IFS= read -r line; do
        i=$((i + 1))
        # First byte: the chunk size the target feeds the framer with.
        { printf '\x40\x02'; printf '%s' "$line"; printf '\x03'; } >"corpus/cola_a_framer/seed-tim55x-$i"
        printf '%s' "${line#s?? LMDscandata }" >"corpus/lmd_scandata/seed-tim55x-$i"
    done <"$FIX/robocup-positioning/tim55x_hardwaremock.colaa.txt"
    printf '%s' "$(head -c 4000 "$FIX/pysicktim/extracted/tim561_demo_data_test.colaa.txt" | sed 's/^sRA LMDscandata //')" \
        >corpus/lmd_scandata/seed-tim561
    if command -v xxd >/dev/null; then
        n=0
        while IFS= read -r hexline && ((n < 20)); do
            n=$((n + 1))
            { printf '\x80'; printf '%s' "$hexline" | xxd -r -p; } >"corpus/cola_b_framer/seed-tim781s-$n"
        done < <(sed -n '1,12p;133,140p' "$FIX/sick_scan_xd/extracted/tim781s_20210125.colab.hex")
    fi
fi

echo "building ${#TARGETS[@]} fuzz targets: ${TARGETS[*]}"
cargo fuzz build -O

failed=()
mkdir -p artifacts
for t in "${TARGETS[@]}"; do
    echo "=== fuzz $t for ${SECS}s"
    mkdir -p "corpus/$t"
    log="artifacts/$t.log"
    rc=0
    cargo fuzz run -O "$t" "corpus/$t" -- -max_total_time="$SECS" -timeout=10 -rss_limit_mb=2048 \
        -print_final_stats=1 >"$log" 2>&1 || rc=$?
    if ((rc == 0)); then
        grep -E '^(Done|stat::number_of_executed_units|stat::peak_rss)' "$log" || true
    else
        tail -n 40 "$log"
        failed+=("$t")
    fi
done

if ((${#failed[@]})); then
    echo "fuzz: FAILED: ${failed[*]} (inputs in fuzz/artifacts/)" >&2
    exit 1
fi
echo "fuzz: all ${#TARGETS[@]} targets ran ${SECS}s without a crash"
