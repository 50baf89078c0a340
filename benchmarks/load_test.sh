#!/usr/bin/env bash
# The README's test command on a busy machine: N runs of `ruff check . && pytest`, each with K
# CPU-bound processes spinning beside it. Reports pass/fail and wall time per run and publishes
# the table through benchmarks/results.py (stamped with commit, machine and date). Takes an hour
# or more at the defaults on 2 cores. A run that exceeds TIMEOUT minutes (default 30, twice CI's limit) is stopped and counted as a failure, with
# the test it was in; each row names the slowest tests of its run.
#
#   benchmarks/load_test.sh [-n RUNS] [-k BURNERS] [-t TIMEOUT_MIN] [-o NAME] [-- PYTEST_ARGS...]
#   [-e LOAD]  (the table goes to docs/results/NAME.md, default load-test; -e says what other
#   CPU-bound load ran beside the tests, e.g. -k 0 -e "4 devlearn sim runs of an experiment")
#   benchmarks/load_test.sh -n 1 -k 1 -- tests/learn     # a quick proof that it works
set -u
cd "$(dirname "$0")/.."
runs=3
burners=4
timeout_min=30
name=load-test
beside=""
while [ $# -gt 0 ]; do
    case "$1" in
        -n) runs="$2"; shift 2 ;;
        -k) burners="$2"; shift 2 ;;
        -t) timeout_min="$2"; shift 2 ;;
        -o) name="$2"; shift 2 ;;
        -e) beside="$2"; shift 2 ;;
        --) shift; break ;;
        *) echo "load_test.sh: unknown option $1 (use -n RUNS -k BURNERS -t TIMEOUT_MIN -o NAME -e LOAD -- PYTEST_ARGS)" >&2; exit 2 ;;
    esac
done
case "$runs$burners$timeout_min" in *[!0-9]*|"") echo "load_test.sh: -n, -k and -t take whole numbers" >&2; exit 2 ;; esac
case "$name" in ""|*[!a-z0-9-]*) echo "load_test.sh: -o $name: a name of lower-case letters, digits and -" >&2; exit 2 ;; esac
pytest_args=("$@")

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
    # -v names each test as it starts, so a stopped run shows where it hung.
    if .venv/bin/ruff check . >"$log" 2>&1 &&
        timeout -k 30 "${timeout_min}m" .venv/bin/pytest -p no:cacheprovider -v --durations=3 "${pytest_args[@]}" >>"$log" 2>&1; then
        result=pass; passed=$((passed + 1))
    else
        rc=$?
        result=FAIL
        if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
            result="FAIL: over ${timeout_min} min in $(grep -E '::' "$log" | tail -1 | cut -d' ' -f1)"
        fi
    fi
    wall=$(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.0f}')" "$start" "$(date +%s.%N)")
    load=$(cut -d' ' -f1 /proc/loadavg)
    summary=$(grep -E '^(FAILED|ERROR)|[0-9]+ (passed|failed)' "$log" | tail -6 | tr '\n' ';' | sed -e 's/=//g' -e 's/^ *//' -e 's/ *$//' -e 's/;$//' -e 's/|/\\|/g')
    slowest=$(sed -n '/slowest 3 durations/,/^$/p' "$log" | grep -E '^[0-9.]+s' | awk '{sub(/\[.*/, "", $3); print $1, $3}' | tr '\n' ';' | sed -e 's/;$//' -e 's/|/\\|/g')
    stop_burners
    if [ "$result" = pass ]; then rm -f "$log"; else echo "run $run: the failing run's output is in $log"; fi
    rows+=("| $run | $result | $wall | $load | ${summary:-see the run} | ${slowest:--} |")
    echo "run $run/$runs: $result in ${wall} s (load ${load}) ${summary}"
done

{
    echo "Each run: \`.venv/bin/ruff check . && .venv/bin/pytest ${pytest_args[*]}\` with $burners busy-loop processes beside it${beside:+, and $beside}."
    echo
    echo "| run | result | wall s | load at end | pytest summary | slowest tests |"
    echo "|---|---|---|---|---|---|"
    printf '%s\n' "${rows[@]}"
    echo
    echo "$passed of $runs runs passed."
} | .venv/bin/python -c 'import sys; from benchmarks.results import publish
print(publish(sys.argv[1], sys.argv[2], sys.stdin.read(), argv=sys.argv[3:]))' \
    "$name" "Load test: $(echo "${pytest_args[*]:-the README test command}") beside ${beside:-$burners CPU-bound processes}" \
    benchmarks/load_test.sh -n "$runs" -k "$burners" -t "$timeout_min" -o "$name" ${beside:+-e "$beside"} \
    ${pytest_args[@]:+--} "${pytest_args[@]}" >/dev/null
out=docs/results/$name.md
echo "wrote $out"
[ "$passed" -eq "$runs" ]
