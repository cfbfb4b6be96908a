# The progress and log contract of the long stages: one line per 10 % on a pipe or file, a live
# line with rate and time left on a terminal, nothing with -q; -v adds the options at the start
# and the elapsed time at the end.

SCENE="$ROOT/scenes/cornell-box.gltf"

# long_stages PREFIX: prints one command per line (the long stages on inputs big enough to
# have ten steps), after making those inputs.
long_stages() {
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 4000 -q
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 64 --height 48 -q
    "$BIN/slice" r.rcv -o s.slc --size 100 -q
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 100 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o vis.vis -q
    cat <<CMDS
vplgen|light paths|$BIN/vplgen $SCENE -o out.vpl --count 4000
receivergen|camera rays|$BIN/receivergen $SCENE -o out.rcv --width 64 --height 48
reference|receivers|$BIN/reference $SCENE v.vpl r.rcv -o out.rad
cluster|slice cuts|$BIN/cluster v.vpl r.rcv s.slc -o out.cut --clusters 100
complete-vis|entries|$BIN/complete-vis $SCENE r.rcv s.slc c.cut -o out.vis
shade|receivers|$BIN/shade r.rcv v.vpl c.cut --vis vis.vis -o out.rad
CMDS
}

test_one_line_per_ten_percent_when_not_a_terminal() {
    long_stages > cmds
    while IFS='|' read -r prog what cmd; do
        $cmd 2> err.txt
        got=$(grep -oE "^$prog: $what [0-9]+ %" err.txt | awk '{ print $(NF-1) }' | tr '\n' ' ')
        [ "$got" = "10 20 30 40 50 60 70 80 90 100 " ] || { echo "$prog: progress lines '$got'"; cat err.txt; return 1; }
        grep -q "^$prog: $what 100 % in [0-9.]* s$" err.txt || { echo "$prog: no closing line"; cat err.txt; return 1; }
        if grep -q $'\r' err.txt; then echo "$prog: carriage returns on a file"; return 1; fi
    done < cmds
}

# complete-vis counts visibility entries, not slices: one slice of every receiver shows its
# progress as its columns are traced (full) or begun (bamc), where a count of slices shows
# nothing below 100 % until the slice is done. On a terminal the first step shows at once.
test_one_large_slice_shows_its_progress() {
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 64 --height 48 -q
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 2000 -q
    "$BIN/slice" r.rcv -o one.slc --size 1000000 -q
    "$BIN/cluster" v.vpl r.rcv one.slc -o one.cut --clusters 100 -q
    [ "$("$BIN/inspect" one.slc --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["counts"]["slices"])')" = 1 ]
    for method in bamc full; do
        script -qec "$BIN/complete-vis $SCENE r.rcv one.slc one.cut -o one.vis --method $method" /dev/null > tty.txt
        grep -qE $'\r'"complete-vis: entries +([0-9]|[1-9][0-9])\.[0-9] % " tty.txt || { echo "$method:"; cat -v tty.txt; return 1; }
        grep -qE "entries 100.0 % in [0-9.]+ s" tty.txt
    done
}

# shade counts receivers once their launch is done, and a slice of more pairs than
# --launch-pairs is shaded in parts of whole 64-row blocks: one slice of every receiver shows
# its progress between its launches, and the radiance is the same to the byte, on OpenCL and
# on the host, and for many small slices batched under the limit.
test_shade_splits_a_large_slice_into_launches_with_the_same_radiance() {
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 64 --height 48 -q
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 2000 -q
    "$BIN/slice" r.rcv -o one.slc --size 1000000 -q
    "$BIN/cluster" v.vpl r.rcv one.slc -o one.cut --clusters 100 -q
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc one.cut -o one.vis -q
    rows=$("$BIN/inspect" one.slc --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["counts"]["receivers"])')
    "$BIN/shade" r.rcv v.vpl one.cut --vis one.vis -o whole.rad -v 2> whole.txt
    [ "$(grep -c 'launch [0-9]*:' whole.txt)" = 1 ]
    # parts of 192 rows (20000 pairs / 100 clusters, down to whole 64-row blocks)
    "$BIN/shade" r.rcv v.vpl one.cut --vis one.vis -o parts.rad -v --launch-pairs 20000 2> parts.txt
    launches=$(grep -c 'launch [0-9]*:' parts.txt)
    [ "$launches" = $(( (rows + 191) / 192 )) ] || { echo "$launches launches for $rows rows"; cat parts.txt; return 1; }
    # each launch names its part: "part K of N of slice 0, R receivers", K counting up, R at most 192
    grep 'launch [0-9]*:' parts.txt | awk -v n="$launches" '{ if ($5 != "part" || $6 != NR || $8 != n || $11 != "0," || $12 > 192) bad = 1 } END { exit bad }' ||
        { cat parts.txt; return 1; }
    [ "$(grep 'launch [0-9]*:' parts.txt | awk '{ s += $12 } END { print s }')" = "$rows" ]
    grep -q "^shade: shadeLanes launch 1: 1 slice, $rows receivers, " whole.txt || { cat whole.txt; return 1; }
    cmp whole.rad parts.rad
    # 50 % is reported after the first launch is done and before the last one is
    first=$(grep -n 'launch 1:' parts.txt | cut -d: -f1)
    half=$(grep -n 'receivers 50 %' parts.txt | cut -d: -f1)
    last=$(grep -n "launch $launches:" parts.txt | cut -d: -f1)
    [ "$first" -lt "$half" ] && [ "$half" -lt "$last" ] || { cat parts.txt; return 1; }
    grep -q 'receivers 100 % in' parts.txt
    "$BIN/shade" r.rcv v.vpl one.cut --vis one.vis -o host-whole.rad --device host -q
    "$BIN/shade" r.rcv v.vpl one.cut --vis one.vis -o host-parts.rad --device host -q --launch-pairs 20000
    cmp host-whole.rad host-parts.rad
    # many slices: batched while under the limit
    "$BIN/slice" r.rcv -o s.slc --size 300 -q
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 100 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o s.vis -q
    "$BIN/shade" r.rcv v.vpl c.cut --vis s.vis -o a.rad -q
    "$BIN/shade" r.rcv v.vpl c.cut --vis s.vis -o b.rad -v --launch-pairs 40000 2> b.txt
    cmp a.rad b.rad
    grep 'launch [0-9]*:' b.txt | awk '{ if ($9 > 40000) bad = 1; if ($5 > 1) batched = 1; n += $7 }
                                        END { exit bad || !batched || n != '"$rows"' }' || { cat b.txt; return 1; }
}

test_quiet_prints_nothing() {
    long_stages > cmds
    while IFS='|' read -r prog what cmd; do
        $cmd -q 2> err.txt > out.txt
        [ ! -s err.txt ] && [ ! -s out.txt ] || { echo "$prog -q printed:"; cat err.txt out.txt; return 1; }
    done < cmds
}

test_verbose_prints_options_first_and_elapsed_time_last() {
    long_stages > cmds
    while IFS='|' read -r prog what cmd; do
        $cmd -v 2> err.txt
        head -n 1 err.txt | grep -qE "^$prog: options .*--seed=|^$prog: options " || { echo "$prog -v: first line"; cat err.txt; return 1; }
        tail -n 1 err.txt | grep -qE "^$prog: done in [0-9.]+ s, peak memory [1-9][0-9]* MiB$" || { echo "$prog -v: last line"; cat err.txt; return 1; }
    done < cmds
    "$BIN/vplgen" "$SCENE" -o x.vpl --count 500 --seed 7 -v 2> err.txt
    head -n 1 err.txt | grep -q -- "--count=500" && head -n 1 err.txt | grep -q -- "--seed=7"
}

test_terminal_shows_percent_rate_and_time_left() {
    # script(1) gives the stage a terminal for stderr
    script -qec "$BIN/vplgen $SCENE -o t.vpl --count 200000" /dev/null > tty.txt
    grep -qE $'\r'"vplgen: light paths +[0-9.]+ % \([0-9.e+]+/s, [0-9]+ s left\)" tty.txt || { cat -v tty.txt | tail -c 600; return 1; }
    grep -qE "light paths 100.0 % in [0-9.]+ s" tty.txt
}
