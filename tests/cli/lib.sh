# Helpers for the CLI tests (sourced by tests/run). $BIN: the programs, $ROOT: the repository.

# expect_exit CODE CMD...: runs CMD, keeps stdout in $OUT_TEXT and stderr in $ERR_TEXT, checks the exit code.
expect_exit() {
    local want=$1; shift
    local o e
    o=$(mktemp); e=$(mktemp)
    set +e
    "$@" >"$o" 2>"$e"
    local got=$?
    set -e
    OUT_TEXT=$(cat "$o"); ERR_TEXT=$(cat "$e"); rm -f "$o" "$e"
    if [ "$got" -ne "$want" ]; then
        echo "expected exit $want, got $got: $*"; echo "stdout: $OUT_TEXT"; echo "stderr: $ERR_TEXT"; return 1
    fi
}

# expect_error CODE PATTERN CMD...: exit CODE, and stderr is exactly one line matching PATTERN (grep -E).
expect_error() {
    local code=$1 pattern=$2; shift 2
    expect_exit "$code" "$@" || return 1
    local lines
    lines=$(printf '%s\n' "$ERR_TEXT" | grep -c .)
    if [ "$lines" -ne 1 ]; then echo "expected one line on stderr, got $lines: $ERR_TEXT"; return 1; fi
    if ! printf '%s\n' "$ERR_TEXT" | grep -qE -- "$pattern"; then echo "stderr '$ERR_TEXT' does not match '$pattern'"; return 1; fi
}

# contains TEXT NEEDLE
contains() {
    if [[ "$1" != *"$2"* ]]; then echo "'$2' not found in: $1"; return 1; fi
}

# json_get FILE.json KEY.PATH: prints a value of a JSON document (python3 ships with the machine).
json_get() {
    python3 -c 'import json,sys
d=json.load(open(sys.argv[1]))
for k in sys.argv[2].split("."):
    d=d[int(k)] if isinstance(d,list) else d[k]
print(json.dumps(d) if isinstance(d,(dict,list)) else d)' "$1" "$2"
}
