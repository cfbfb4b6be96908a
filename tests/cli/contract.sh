# The command-line contract of every program: --help, --version, usage errors, bad files.

PROGRAMS="vplgen receivergen slice cluster complete-vis shade reference combine inspect"

test_help_and_version_for_every_program() {
    for p in $PROGRAMS; do
        expect_exit 0 "$BIN/$p" --help
        contains "$OUT_TEXT" "Usage"
        contains "$OUT_TEXT" "--help"
        expect_exit 0 "$BIN/$p" --version
        [ "$OUT_TEXT" = "$p 0.1.0" ] || { echo "$p --version printed '$OUT_TEXT'"; return 1; }
    done
}

# The scripts of pipelines/: --help prints what the script does (exit 0); the benchmarks refuse an
# option, a second argument or a folder without the programs with one line (exit 2) before they
# write anything, so bench/ keeps its last results.
test_help_and_usage_errors_for_the_pipelines_scripts() {
    for p in compare sweep subdivide mask-grille bench-vis bench-shade bench-sweep bench-paper; do
        expect_exit 0 "$ROOT/pipelines/$p" --help
        contains "$OUT_TEXT" "$p"
        [ "$(printf '%s\n' "$OUT_TEXT" | wc -l)" -ge 2 ] || { echo "$p --help printed '$OUT_TEXT'"; return 1; }
    done
    local before
    before=$(cd "$ROOT" && cat bench/*.md 2>/dev/null | md5sum)
    for p in bench-vis bench-shade bench-sweep bench-paper; do
        expect_error 2 "^$p: error: unknown option '--fast'" "$ROOT/pipelines/$p" --fast
        expect_error 2 "^$p: error: too many arguments" "$ROOT/pipelines/$p" build/bin extra
        expect_error 2 "^$p: error: no-such-dir/[a-z-]*: no such program" "$ROOT/pipelines/$p" no-such-dir
    done
    [ "$(cd "$ROOT" && cat bench/*.md 2>/dev/null | md5sum)" = "$before" ] || { echo "a refused benchmark changed bench/"; return 1; }
    expect_exit 2 "$ROOT/pipelines/sweep" only-one-argument
}

test_unknown_option_is_a_usage_error() {
    s="$ROOT/scenes/cornell-box.gltf"
    expect_error 2 "^vplgen: error: .*--no-such-option" "$BIN/vplgen" "$s" -o v.vpl --no-such-option
    expect_error 2 "^receivergen: error: .*--no-such-option" "$BIN/receivergen" "$s" -o r.rcv --no-such-option
    expect_error 2 "^reference: error: .*--no-such-option" "$BIN/reference" "$s" v.vpl r.rcv -o x.rad --no-such-option
    expect_error 2 "^combine: error: .*--no-such-option" "$BIN/combine" r.rcv x.rad -o x.exr --no-such-option
    expect_error 2 "^inspect: error: .*--no-such-option" "$BIN/inspect" v.vpl --no-such-option
    expect_error 2 "^slice: error: .*--no-such-option" "$BIN/slice" r.rcv -o s.slc --no-such-option
    expect_error 2 "^cluster: error: .*--no-such-option" "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --no-such-option
    expect_error 2 "^complete-vis: error: .*--no-such-option" "$BIN/complete-vis" "$s" r.rcv s.slc c.cut -o v.vis --no-such-option
    expect_error 2 "^shade: error: .*--no-such-option" "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o x.rad --no-such-option
    [ -z "$(ls)" ] || { echo "a usage error left files: $(ls)"; return 1; }
}

test_missing_argument_is_a_usage_error() {
    expect_error 2 "^vplgen: error: .*-o" "$BIN/vplgen" "$ROOT/scenes/cornell-box.gltf"
    expect_error 2 "^inspect: error: FILE is required" "$BIN/inspect"
}

test_bad_option_value_is_a_usage_error() {
    expect_error 2 "^receivergen: error: .*--spp" "$BIN/receivergen" "$ROOT/scenes/cornell-box.gltf" -o r.rcv --spp 3
    [ ! -e r.rcv ]
    expect_error 2 "^vplgen: error: --count" "$BIN/vplgen" "$ROOT/scenes/cornell-box.gltf" -o v.vpl --count -5
    # a number out of range names the range, in numbers of a readable size
    expect_error 2 "^vplgen: error: --count: must be a number of at least 1, not 0 " "$BIN/vplgen" "$ROOT/scenes/cornell-box.gltf" -o v.vpl --count 0
    [ ! -e v.vpl ]
    expect_error 2 "^inspect: error: --slice: Value -1 not in range 0 to [0-9]{1,15} " "$BIN/inspect" v.vpl --slice -1
    expect_error 2 "^inspect: error: --heatmap-max must be above 0 and at most 1, not 0 " "$BIN/inspect" v.vpl --heatmap-max 0
    expect_error 2 "^inspect: error: --heatmap-max must be above 0 and at most 1, not 1.5 " "$BIN/inspect" v.vpl --heatmap-max 1.5
}

test_missing_file_names_the_file() {
    expect_error 1 "^inspect: error: nothere.vpl: cannot open: No such file or directory$" "$BIN/inspect" nothere.vpl
    expect_error 1 "^vplgen: error: nothere.gltf: cannot open" "$BIN/vplgen" nothere.gltf -o v.vpl
    [ ! -e v.vpl ]
}

test_file_of_another_type_is_refused() {
    echo "just some text" > notes.txt
    expect_error 1 "^inspect: error: notes.txt: offset 0: not an intermediate file of this project \(wrong magic\)$" "$BIN/inspect" notes.txt
    expect_error 1 "^vplgen: error: notes.txt: " "$BIN/vplgen" notes.txt -o v.vpl
}

# --threads N: every thread a stage starts counted (a preload library wraps pthread_create). With
# N, the stage starts at most N - 1 (the main thread is the N-th), its input readers included:
# with 1, none. shade on PoCL is counted on the host path, PoCL's own threads being sized by
# --threads too (test_shade_threads_size_pocls_cpu_device). The outputs are those of 2 threads
# (whose run, the first, is counted too: at most 1 thread).
test_threads_n_starts_at_most_n_minus_1_threads_in_every_stage() {
    local shim="$BIN/../lib/count_threads.so" SCENE="$ROOT/scenes/cornell-box.gltf"
    [ -f "$shim" ] || { echo "missing $shim (make all builds it)"; return 1; }
    counted() {  # counted N NAME CMD...: runs CMD with --threads N (stdin: $FROM), checks the threads it started
        local n=$1 name=$2; shift 2
        COUNT_THREADS_OUT="$PWD/count" LD_PRELOAD="$shim" ASAN_OPTIONS="${ASAN_OPTIONS:-}:verify_asan_link_order=0" \
            "$@" --threads "$n" -q < "${FROM:-/dev/null}"
        local started peak
        read -r started peak < count
        if [ "$started" -gt $((n - 1)) ] || [ "$peak" -gt $((n - 1)) ]; then
            echo "$name --threads $n started $started threads, $peak at once"; return 1
        fi
        rm -f count
    }
    for n in 2 1 3; do  # 2 first: the files the others must give
        counted $n vplgen "$BIN/vplgen" "$SCENE" -o v$n.vpl --count 1500
        counted $n receivergen "$BIN/receivergen" "$SCENE" -o r$n.rcv --width 48 --height 36
        counted $n slice "$BIN/slice" r2.rcv -o s$n.slc --size 400
        counted $n cluster "$BIN/cluster" v2.vpl r2.rcv s2.slc -o c$n.cut --clusters 100
        counted $n complete-vis "$BIN/complete-vis" "$SCENE" r2.rcv s2.slc c2.cut -o v$n.vis
        FROM=<(cat r2.rcv) counted $n "complete-vis (receivers from a pipe)" "$BIN/complete-vis" "$SCENE" - s2.slc c2.cut -o p$n.vis
        counted $n shade "$BIN/shade" r2.rcv v2.vpl c2.cut --vis v2.vis -o a$n.rad --device host
        counted $n reference "$BIN/reference" "$SCENE" v2.vpl r2.rcv -o ref$n.rad
        cmp v2.vpl v$n.vpl && cmp r2.rcv r$n.rcv && cmp s2.slc s$n.slc && cmp c2.cut c$n.cut
        cmp v2.vis v$n.vis && cmp v2.vis p$n.vis && cmp a2.rad a$n.rad && cmp ref2.rad ref$n.rad
    done
}
