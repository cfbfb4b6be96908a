# Faults: a killed stage leaves no output, a full disk and unreadable inputs give clear errors,
# parameters beyond the machine's memory are refused up front.

SCENE="$ROOT/scenes/cornell-box.gltf"

test_sigkill_while_writing_leaves_no_output_and_a_rerun_completes() {
    "$BIN/vplgen" "$SCENE" -o big.vpl --count 4000000 -q &
    pid=$!
    sleep 0.7
    kill -9 $pid
    set +e; wait $pid; rc=$?; set -e
    [ "$rc" -eq 137 ] || { echo "vplgen was not killed mid-run (exit $rc): make the run longer"; return 1; }
    [ ! -e big.vpl ] || { echo "a killed stage left big.vpl"; return 1; }
    # make would rerun it: the target does not exist. A rerun completes and replaces nothing half-written.
    "$BIN/vplgen" "$SCENE" -o big.vpl --count 1000 -q
    "$BIN/inspect" big.vpl > /dev/null
}

# SIGTERM, SIGHUP and SIGINT (kill, a closed terminal, Ctrl-C) end a stage with the signal's
# status after removing its temporary output; SIGKILL cannot be caught, and leaves one behind.
test_termination_signals_remove_the_temporary_output() {
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 20000 -q
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 320 --height 240 -q
    "$BIN/slice" r.rcv -o s.slc -q
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut -q
    for sig in TERM HUP INT; do
        # Started with the signals at their default actions: a shell's background job ignores
        # SIGINT, and one run under nohup SIGHUP (a signal ignored from the start stays ignored).
        python3 -c 'import os, signal, sys
for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP): signal.signal(s, signal.SIG_DFL)
os.execv(sys.argv[1], sys.argv[1:])' "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o f.vis --method full -q &
        pid=$!
        # complete-vis writes each slice as it is made: wait for the temporary file to appear
        # (about 0.6 s after the start on the sanitizer build; once over 30 s on a busy machine,
        # so up to 120 s), or for the run to end without it.
        for _ in $(seq 2400); do
            compgen -G 'f.vis.tmp.*' > /dev/null && break
            kill -0 $pid 2> /dev/null || break
            sleep 0.05
        done
        compgen -G 'f.vis.tmp.*' > /dev/null || { echo "SIG$sig: no temporary output appeared ($(kill -0 $pid 2> /dev/null && echo 'in 120 s' || echo 'the run ended first'))"; return 1; }
        kill -$sig $pid
        set +e; wait $pid; rc=$?; set -e
        [ "$rc" -eq $((128 + $(kill -l $sig))) ] || { echo "SIG$sig: exit $rc, not the signal's (the run ended first? make it longer)"; return 1; }
        [ ! -e f.vis ] || { echo "SIG$sig left f.vis"; return 1; }
        ! compgen -G 'f.vis.tmp.*' > /dev/null || { echo "SIG$sig left $(compgen -G 'f.vis.tmp.*')"; return 1; }
    done
}

test_full_disk_gives_a_clear_error() {
    expect_error 1 "^vplgen: error: <stdout>: write failed: No space left on device$" sh -c "'$BIN/vplgen' '$SCENE' -o - --count 100000 -q > /dev/full"
}

test_unreadable_inputs_give_clear_errors() {
    mkdir adir
    expect_error 1 "^inspect: error: adir: is a directory$" "$BIN/inspect" adir
    expect_error 1 "^slice: error: missing.rcv: cannot open: No such file or directory$" "$BIN/slice" missing.rcv -o s.slc
    [ ! -e s.slc ]
    expect_error 1 "^vplgen: error: adir: " "$BIN/vplgen" adir -o v.vpl
}

test_parameters_beyond_memory_are_refused_up_front() {
    expect_error 2 "^vplgen: error: --count VPLs needs about [0-9.]+ GiB of memory, [0-9.]+ GiB is available" \
        "$BIN/vplgen" "$SCENE" -o v.vpl --count 1000000000000
    [ ! -e v.vpl ]
    # receivergen holds a few blocks of receivers, but its file must fit on the disk: 46000 x
    # 46000 receivers make 252 GiB (checked where the disk has less free).
    local free_kib
    free_kib=$(df -Pk . | awk 'NR == 2 { print $4 }')
    if [ "$free_kib" -lt $((252 * 1024 * 1024)) ]; then
        expect_error 2 "^receivergen: error: --width x --height x --spp receivers need about 252.[0-9]+ GiB of disk for r.rcv, [0-9.]+ GiB is free" \
            "$BIN/receivergen" "$SCENE" -o r.rcv --width 46000 --height 46000 --spp 1
        [ ! -e r.rcv ]
    fi
}

test_output_directory_missing_gives_a_clear_error() {
    expect_error 1 "^vplgen: error: no/such/dir/v.vpl: cannot create: No such file or directory$" \
        "$BIN/vplgen" "$SCENE" -o no/such/dir/v.vpl --count 10
}

# An output that names a folder is refused before any work (it used to fail only at the end,
# when the finished file was renamed onto the folder), and the folder is left as it was.
test_output_naming_a_folder_gives_a_clear_error() {
    mkdir out.vpl
    expect_error 1 "^vplgen: error: out.vpl: is a folder, not a file to write$" "$BIN/vplgen" "$SCENE" -o out.vpl --count 10
    [ -z "$(ls -A out.vpl)" ]
    contains "$ERR_TEXT" "folder"
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 4 --height 3 -q
    mkdir s.slc
    expect_error 1 "^slice: error: s.slc: is a folder" "$BIN/slice" r.rcv -o s.slc
}
