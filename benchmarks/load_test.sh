#!/usr/bin/env bash
# The README's test command on a busy machine: N runs of `ruff check . && pytest`, each with K
# CPU-bound processes spinning beside it. Reports pass/fail and wall time per run and writes
# docs/results/load-test.md (commit, machine, date). Takes ~30 min at the defaults.
#
#   benchmarks/load_test.sh [-n RUNS] [-k BURNERS] [-- PYTEST_ARGS...]
#   benchmarks/load_test.sh -n 1 -k 1 -- tests/learn     # a quick proof that it works
set -u
cd "$(dirname "$0")/.."
runs=3
burners=4
while [ $# -gt 0 ]; do
    case "$1" in
        -n) runs="$2"; shift 2 ;;
        -k) burners="$2"; shift 2 ;;
        --) shift; break ;;
        *) echo "load_test.sh: unknown option $1 (use -n RUNS -k BURNERS -- PYTEST_ARGS)" >&2; exit 2 ;;
    esac
done
case "$runs$burners" in *[!0-9]*) echo "load_test.sh: -n and -k take whole numbers" >&2; exit 2 ;; esac
pytest_args=("$@")
out=docs/results/load-test.md
mkdir -p docs/results

burner_pids=()
stop_burners() {
    for pid in "${burner_pids[@]}"; do kill "$pid" 2>/dev/null; done
    wait "${burner_pids[@]}" 2>/dev/null
    burner_pids=()
}
trap stop_burners EXIT INT TERM

rows=()
passed=0
for run in $(seq 1 "$runs"); do
    for _ in $(seq 1 "$burners"); do
        python3 -c 'while True: pass' &
        burner_pids+=("$!")
    done
    start=$(date +%s.%N)
    log=$(mktemp)
    if .venv/bin/ruff check . >"$log" 2>&1 && .venv/bin/pytest -p no:cacheprovider "${pytest_args[@]}" >>"$log" 2>&1; then
        result=pass; passed=$((passed + 1))
    else
        result=FAIL
    fi
    wall=$(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.0f}')" "$start" "$(date +%s.%N)")
    load=$(cut -d' ' -f1 /proc/loadavg)
    summary=$(grep -E '^(FAILED|ERROR)|[0-9]+ (passed|failed)' "$log" | tail -6 | tr '\n' ';' | sed -e 's/;$//' -e 's/|/\\|/g')
    stop_burners
    rm -f "$log"
    rows+=("| $run | $result | $wall | $load | ${summary:-see the run} |")
    echo "run $run/$runs: $result in ${wall} s (load ${load}) ${summary}"
done

{
    echo "# Load test: the README's test command beside CPU-bound processes"
    echo
    echo "Written by \`benchmarks/load_test.sh -n $runs -k $burners${pytest_args:+ -- ${pytest_args[*]}}\`."
    echo "Commit $(git rev-parse --short HEAD)$(git diff --quiet || echo ' (with local changes)'),"
    echo "$(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')), $(date -u '+%Y-%m-%d %H:%M UTC')."
    echo
    echo "Each run: \`.venv/bin/ruff check . && .venv/bin/pytest ${pytest_args[*]}\` with $burners busy-loop processes beside it."
    echo
    echo "| run | result | wall s | load at end | pytest summary |"
    echo "|---|---|---|---|---|"
    printf '%s\n' "${rows[@]}"
    echo
    echo "$passed of $runs runs passed."
} >"$out"
echo "wrote $out"
[ "$passed" -eq "$runs" ]
