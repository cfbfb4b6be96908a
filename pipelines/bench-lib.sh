# Sourced by the pipelines/bench-* scripts. bench_args NAME PROGRAM "$@": --help prints the
# script's header comment; an option or a second argument is refused with one line (exit 2);
# otherwise sets bin to the folder of the programs (the argument, build/bin by default), which
# must hold PROGRAM. Each script checks its arguments before it writes anything.
bench_args() {
    local name=$1 program=$2
    shift 2
    case "${1:-}" in
        -h | --help)
            sed -n '2,/^[^#]/{/^#/s/^# \{0,1\}//p}' "$0"
            exit 0
            ;;
        -*)
            echo "$name: error: unknown option '$1' (usage: pipelines/$name [BIN])" >&2
            exit 2
            ;;
    esac
    if [ $# -gt 1 ]; then
        echo "$name: error: too many arguments (usage: pipelines/$name [BIN])" >&2
        exit 2
    fi
    bin=${1:-build/bin}
    if [ ! -x "$bin/$program" ]; then
        echo "$name: error: $bin/$program: no such program (build with make, or name the folder of the programs)" >&2
        exit 2
    fi
}

# bench_publish DIR FILE...: DIR's files into bench/ under the same names, all copied beside
# their targets first and then renamed, so that bench/ holds either the last run's files or
# this run's, never a mix or a partial file.
bench_publish() {
    local dir=$1 f
    shift
    mkdir -p bench
    for f in "$@"; do cp "$dir/$f" "bench/$f.tmp"; done
    for f in "$@"; do mv "bench/$f.tmp" "bench/$f"; done
}
