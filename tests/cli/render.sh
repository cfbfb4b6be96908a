# pipelines/render.mk: only what a changed parameter touches reruns; PIPE=1 gives the same image.

render() { make --no-print-directory -s -C "$ROOT" -f pipelines/render.mk render BIN="$BIN" OUT="$PWD/${OUTDIR:-out}" WIDTH=40 HEIGHT=30 VPLS=2000 SLICE=300 "$@"; }
mtime() { stat -c %.Y "out/$1"; }

test_changed_clusters_rerun_only_downstream_stages() {
    render CLUSTERS=200 > log1 2>&1
    [ -s out/image.png ]
    declare -A t0 t1 t2
    files="vpls.vpl receivers.rcv slices.slc cuts.cut vis.vis radiance.rad image.exr"
    for f in $files; do t0[$f]=$(mtime $f); done
    sleep 1.1
    render CLUSTERS=200 > log2 2>&1
    for f in $files; do
        [ "$(mtime $f)" = "${t0[$f]}" ] || { echo "$f reran although nothing changed"; cat log2; return 1; }
    done
    render CLUSTERS=300 > log3 2>&1
    for f in vpls.vpl receivers.rcv slices.slc; do
        [ "$(mtime $f)" = "${t0[$f]}" ] || { echo "$f reran although only CLUSTERS changed"; return 1; }
    done
    for f in cuts.cut vis.vis radiance.rad image.exr; do
        [ "$(mtime $f)" != "${t0[$f]}" ] || { echo "$f did not rerun"; return 1; }
    done
    "$BIN/inspect" out/cuts.cut --json > c.json
    [ "$(json_get c.json parameters.clusters)" = 300 ]
}

test_pipe_gives_the_same_radiance() {
    render CLUSTERS=100 > log1 2>&1
    OUTDIR=out2 render CLUSTERS=100 PIPE=1 > log2 2>&1
    [ ! -e out2/vis.vis ]
    cmp out/radiance.rad out2/radiance.rad
    [ -s out2/image.png ]
}
