# The lightcut pipeline through the programs: slice, cluster, complete-vis --method full, shade --device host.

SCENE="$ROOT/scenes/cornell-box.gltf"

make_inputs() {
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 1500 -q
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 48 --height 36 -q
    "$BIN/slice" r.rcv -o s.slc --size 400 -q
}

test_lightcuts_with_every_cluster_match_the_reference() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 1500 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o - --method full -q | "$BIN/shade" r.rcv v.vpl c.cut --vis - -o lc.rad -q
    "$BIN/reference" "$SCENE" v.vpl r.rcv -o ref.rad -q
    "$BIN/combine" r.rcv lc.rad -o lc.exr -q
    "$BIN/combine" r.rcv ref.rad -o ref.exr -q
    idiff -q -fail 1e-4 -failrelative 1e-4 ref.exr lc.exr || { idiff ref.exr lc.exr; return 1; }
}

test_inspect_reports_visibility_totals() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 100 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o vis.vis --keep-mask --method full -q
    "$BIN/inspect" vis.vis --json > vis.json
    [ "$(json_get vis.json kind)" = visibility ]
    [ "$(json_get vis.json counts.sample_fraction)" = 1.0 ]
    [ "$(json_get vis.json counts.rays_traced)" = "$(json_get vis.json counts.entries)" ]
    [ "$(json_get vis.json metadata.sample_fraction)" = 1.0 ]
    [ "$(json_get vis.json metadata.rays_traced)" = "$(json_get vis.json metadata.entries)" ]
    [ "$(json_get vis.json counts.columns_stored_as_references)" = 0 ]
    # bamc stores each verified match as a reference to its basis column: the file is smaller,
    # and reads back to the same entries as the bamc run wrote them.
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o bamc.vis -q
    "$BIN/inspect" bamc.vis --json > bamc.json
    [ "$(json_get bamc.json counts.columns_stored_as_references)" = "$(( $(json_get bamc.json metadata.matches) + $(json_get bamc.json counts.columns_proven) ))" ]
    [ "$(json_get bamc.json metadata.matches)" -gt 0 ]
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o full.vis --method full -q
    [ "$(stat -c %s bamc.vis)" -lt "$(( $(stat -c %s full.vis) * 3 / 4 ))" ]
    "$BIN/inspect" s.slc c.cut > both.txt
    grep -q "kind        slices" both.txt
    grep -q "kind        cuts" both.txt
}

# Every method of complete-vis too; 5 threads: more than the test machine's cores.
test_stage_outputs_byte_identical_on_1_2_and_5_threads() {
    make_inputs
    local t m f
    for t in 1 2 5; do
        "$BIN/slice" r.rcv -o s$t.slc --size 400 --threads $t -q
        "$BIN/cluster" v.vpl r.rcv s.slc -o c$t.cut --clusters 200 --threads $t -q
        "$BIN/complete-vis" "$SCENE" r.rcv s.slc c1.cut -o v$t.vis --threads $t -q
        for m in full amc gauss; do "$BIN/complete-vis" "$SCENE" r.rcv s.slc c1.cut -o $m$t.vis --method $m --threads $t -q; done
        "$BIN/complete-vis" "$SCENE" r.rcv s.slc c1.cut -o paper$t.vis --paper --keep-mask --threads $t -q
        "$BIN/shade" r.rcv v.vpl c1.cut --vis v1.vis -o r$t.rad --threads $t -q
    done
    for t in 2 5; do
        for f in s$t.slc c$t.cut v$t.vis full$t.vis amc$t.vis gauss$t.vis paper$t.vis r$t.rad; do
            cmp ${f/$t./1.} $f || { echo "$f differs from 1 thread's"; return 1; }
        done
    done
}

test_cuts_made_from_other_slices_are_refused() {
    make_inputs
    "$BIN/slice" r.rcv -o other.slc --size 200 -q
    "$BIN/cluster" v.vpl r.rcv other.slc -o c.cut --clusters 50 -q
    expect_error 1 "^complete-vis: error: c.cut: not made from s.slc \(its slices: .*rerun cluster" \
        "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o x.vis
    [ ! -e x.vis ]
}

test_visibility_made_from_other_cuts_is_refused() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o a.cut --clusters 50 -q
    "$BIN/cluster" v.vpl r.rcv s.slc -o b.cut --clusters 60 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc a.cut -o a.vis -q
    expect_error 1 "^shade: error: a.vis: not made from b.cut \(its cuts: .*rerun complete-vis" \
        "$BIN/shade" r.rcv v.vpl b.cut --vis a.vis -o x.rad
    [ ! -e x.rad ]
}

test_slices_of_other_receivers_are_refused() {
    make_inputs
    "$BIN/receivergen" "$SCENE" -o r2.rcv --width 40 --height 30 -q
    expect_error 1 "^cluster: error: s.slc: not made from r2.rcv \(its receivers: " "$BIN/cluster" v.vpl r2.rcv s.slc -o x.cut
    [ ! -e x.cut ]
}

test_truncated_visibility_stream_is_refused() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 50 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o v.vis -q
    size=$(stat -c %s v.vis)
    head -c $((size / 2)) v.vis > half.vis
    expect_error 1 "^shade: error: <stdin>: offset [0-9]+: truncated" sh -c "cat half.vis | '$BIN/shade' r.rcv v.vpl c.cut --vis - -o x.rad -q"
    [ ! -e x.rad ]
}

test_bamc_byte_identical_on_1_and_2_threads_and_diff() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 300 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o b1.vis --threads 1 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o b2.vis --threads 2 -q
    cmp b1.vis b2.vis
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o full.vis --method full -q
    "$BIN/inspect" --diff full.vis b1.vis --json > d.json
    python3 -c 'import json,sys; d=json.load(open("d.json")); f=d["mismatch_fraction"]; sys.exit(0 if 0 <= f < 0.01 and len(d["slices"]) > 0 else 1)'
    "$BIN/inspect" b1.vis --json > b.json
    python3 -c 'import json,sys; c=json.load(open("b.json"))["counts"]; sys.exit(0 if c["rays_traced"] == c["rays_sampled"] + c["rays_verification"] + c["rays_full"] and c["sample_fraction"] < 1 else 1)'
    # each ablation, and the paper's own rate: recorded in the parameters, another lineage, and
    # under 1 % of the entries wrong (all three ablations at once reach 1.2 % on these inputs)
    for opt in "sampling uniform" "rate static" "match random" "rate adaptive"; do
        set -- $opt
        "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o abl.vis --$1 $2 -q
        "$BIN/inspect" abl.vis --json > abl.json
        [ "$(json_get abl.json parameters.$1)" = $2 ]
        [ "$(json_get abl.json id)" != "$(json_get b.json id)" ]
        "$BIN/inspect" --diff full.vis abl.vis --json > da.json
        python3 -c 'import json,sys; f=json.load(open("da.json"))["mismatch_fraction"]; sys.exit(0 if 0 <= f < 0.01 else 1)' ||
            { echo "--$1 $2: mismatch $(json_get da.json mismatch_fraction)"; return 1; }
    done
    "$BIN/cluster" v.vpl r.rcv s.slc -o other.cut --clusters 100 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc other.cut -o other.vis -q
    expect_error 1 "^inspect: error: other.vis: made from other cuts than full.vis" "$BIN/inspect" --diff full.vis other.vis
}

test_paper_preset_is_the_papers_options() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 300 -q
    paper="--rate adaptive --match random --basis empty --groups own --min-rows 0 --trace-rest 0"
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o p.vis --paper -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o e.vis $paper --shaft off -q
    cmp p.vis e.vis
    "$BIN/inspect" p.vis --json > p.json
    for kv in rate=adaptive match=random basis=empty groups=own shaft=False min_rows=0 trace_rest=0.0 alpha=0.025 sampling=importance; do
        [ "$(json_get p.json parameters.${kv%%=*})" = "${kv#*=}" ] || { echo "$kv: $(json_get p.json parameters.${kv%%=*})"; return 1; }
    done
    # -v says the choices --paper made (its options line shows the command line's defaults)
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o pv.vis --paper -v 2> pv.txt
    grep -qx "complete-vis: --paper sets --rate=adaptive --match=random --basis=empty --groups=own --shaft=off --min-rows=0 --trace-rest=0" pv.txt || { cat pv.txt; return 1; }
    cmp p.vis pv.vis
    # an option given with --paper wins over the paper's choice, whichever comes first
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o ps.vis --shaft on --paper --rate static -v 2> ps.txt
    grep -qx "complete-vis: --paper sets --match=random --basis=empty --groups=own --min-rows=0 --trace-rest=0" ps.txt || { cat ps.txt; return 1; }
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o es.vis --rate static --match random --basis empty --groups own --min-rows 0 --trace-rest 0 --shaft on -q
    cmp ps.vis es.vis
    "$BIN/inspect" ps.vis --json > ps.json
    [ "$(json_get ps.json parameters.shaft)" = True ] && [ "$(json_get ps.json parameters.rate)" = static ]
    [ "$(json_get ps.json counts.columns_proven)" -gt 0 ]
    # the default is not the paper's
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o d.vis -q
    ! cmp -s d.vis p.vis
    "$BIN/inspect" d.vis --json > d.json
    [ "$(json_get d.json id)" != "$(json_get p.json id)" ]
}

test_opencl_shade_with_every_cluster_matches_the_reference() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 1500 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o - --method full -q | "$BIN/shade" r.rcv v.vpl c.cut --vis - -o cl.rad -q
    "$BIN/reference" "$SCENE" v.vpl r.rcv -o ref.rad -q
    "$BIN/combine" r.rcv cl.rad -o cl.exr -q
    "$BIN/combine" r.rcv ref.rad -o ref.exr -q
    idiff -q -fail 1e-4 -failrelative 1e-4 ref.exr cl.exr || { idiff ref.exr cl.exr; return 1; }
}

# --threads N sizes PoCL's CPU device too (its compute units are its threads), over the
# environment's POCL_MAX_PTHREAD_COUNT (PoCL 3's name); without --threads the environment's value
# stands.
test_shade_threads_size_pocls_cpu_device() {
    local pocl="Portable Computing Language, CPU"
    expect_exit 0 "$BIN/shade" --list-devices --threads 3
    printf '%s\n' "$OUT_TEXT" | grep -F "$pocl" | grep -q ", 3 compute units\]$" || { echo "$OUT_TEXT"; return 1; }
    expect_exit 0 env POCL_MAX_PTHREAD_COUNT=1 "$BIN/shade" --list-devices --threads 3
    printf '%s\n' "$OUT_TEXT" | grep -F "$pocl" | grep -q ", 3 compute units\]$" || { echo "$OUT_TEXT"; return 1; }
    expect_exit 0 env POCL_MAX_PTHREAD_COUNT=1 "$BIN/shade" --list-devices
    printf '%s\n' "$OUT_TEXT" | grep -F "$pocl" | grep -q ", 1 compute unit\]$" || { echo "$OUT_TEXT"; return 1; }
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 100 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o v.vis -q
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o a.rad --threads 3 -v 2> v.txt
    grep -q "^shade: OpenCL device .*(Portable Computing Language, 3 compute units), kernel shadeLanes$" v.txt || { cat v.txt; return 1; }
}

test_shade_devices() {
    expect_exit 0 "$BIN/shade" --list-devices
    contains "$OUT_TEXT" "host"
    contains "$OUT_TEXT" "0:0"
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 100 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o v.vis -q
    expect_error 1 "^shade: error: no OpenCL device matches 'no-such-device'" "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o x.rad --device no-such-device
    [ ! -e x.rad ]
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o a.rad --device 0 --stats -q 2> stats.txt
    grep -q "kernel shadeLanes on .*pair evaluations/s" stats.txt  # a CPU device: the lanes kernel
    grep -qE "launch time: min [0-9.]+ ms, median [0-9.]+ ms, max [0-9.]+ ms" stats.txt
    # the kernels shade the columns some receiver of their slice sees, at most all of them
    read -r shaded total < <(sed -nE 's/^shade: ([0-9]+) of ([0-9]+) columns shaded \([0-9.]+ %; the others hidden from every receiver of their slice\)$/\1 \2/p' stats.txt)
    [ -n "$total" ] && [ "$shaded" -gt 0 ] && [ "$shaded" -le "$total" ] || { cat stats.txt; return 1; }
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o v.rad -v 2> v.txt  # -v: each launch named and timed
    grep -qE "^shade: shadeLanes launch 1: [0-9]+ slices?, [0-9]+ receivers, [0-9]+ pairs, [0-9.]+ ms$" v.txt
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o r.rad --kernel rows --stats -q 2> rows.txt
    grep -q "kernel shadeRows on .*pair evaluations/s" rows.txt
    grep -qE "^shade: $shaded of $total columns shaded " rows.txt || { cat rows.txt; return 1; }  # shadeRows takes the same columns
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o b.rad --device host -q
    # no OpenCL platform at all (the ICD loader pointed at an empty folder): refused with the way
    # out named, and the host path still shades, the same file
    mkdir -p no-icd
    expect_error 1 "^shade: error: no OpenCL device found .*--device host shades without OpenCL" env OCL_ICD_VENDORS="$PWD/no-icd" "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o n.rad
    [ ! -e n.rad ]
    OCL_ICD_VENDORS="$PWD/no-icd" "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o n.rad --device host -q
    cmp b.rad n.rad
    # one slice per launch: many launches, each submitted while the one before runs; each
    # receiver's sum lies within one launch, so the file is the same
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o one.rad --batch 1 --stats -q 2> one.txt
    cmp a.rad one.rad
    [ "$(grep -o '[0-9]* launches' one.txt | cut -d' ' -f1)" -gt 1 ]
    for f in a r b; do "$BIN/combine" r.rcv $f.rad -o $f.exr -q; done
    idiff -q -fail 1e-4 -failrelative 1e-4 b.exr a.exr || { idiff b.exr a.exr; return 1; }
    idiff -q -fail 1e-4 -failrelative 1e-4 b.exr r.exr || { idiff b.exr r.exr; return 1; }
    expect_error 2 "^shade: error: --kernel: scalar not in" "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o y.rad --kernel scalar
    [ ! -e y.rad ]
    expect_error 2 "^shade: error: RECEIVERS is required" "$BIN/shade" --vis v.vis -o y.rad
}

test_baseline_methods_run_and_count_their_rays() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 200 -q
    for m in amc gauss; do
        "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o $m.vis --method $m -q
        "$BIN/inspect" $m.vis --json > $m.json
        python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); m=d["metadata"]; sys.exit(0 if m["method"] == sys.argv[2] and m["rays_traced"] == m["rays_sampled"] + m["rays_verification"] + m["rays_full"] and 0 < m["sample_fraction"] < 1 else 1)' $m.json $m
        "$BIN/shade" r.rcv v.vpl c.cut --vis $m.vis -o $m.rad -q
    done
}

# complete-vis at 200 clusters with its defaults (k.vis, k.json, its -v in k.log) and with the
# options after KEY DEFAULT VALUE (e.vis, e.json): the parameter KEY reads DEFAULT, then VALUE,
# and the two files' lineages differ.
run_with_and_without() {
    local key=$1 default=$2 value=$3
    shift 3
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 200 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o k.vis -v 2> k.log
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o e.vis "$@" -q
    "$BIN/inspect" k.vis --json > k.json
    "$BIN/inspect" e.vis --json > e.json
    [ "$(json_get k.json "parameters.$key")" = "$default" ] && [ "$(json_get e.json "parameters.$key")" = "$value" ]
    [ "$(json_get k.json id)" != "$(json_get e.json id)" ]
}

# --basis: constant (default) matches columns no basis column matches against the all-1s / all-0s
# column; empty is the paper's rule. Another parameter, another lineage; a bad value is refused.
test_basis_option_reaches_the_file() {
    run_with_and_without basis constant empty --basis empty
    # the empty basis fully traces every group's first column: more full-column rays
    [ "$(json_get e.json metadata.rays_full)" -gt "$(json_get k.json metadata.rays_full)" ]
    # inspect tells the constant matches apart: some here, none with the empty basis
    [ "$(json_get k.json counts.columns_constant)" -gt 0 ] && [ "$(json_get e.json counts.columns_constant)" = 0 ]
    [ "$(json_get k.json counts.columns_constant)" -le "$(json_get k.json counts.columns_stored_as_references)" ]
    # -v says the same: columns traced fully, matched, of those constant
    grep -q "$(json_get k.json counts.columns) columns: $(json_get k.json metadata.columns_full) traced fully, $(json_get k.json metadata.matches) matched ($(json_get k.json counts.columns_constant) to the constant column), $(json_get k.json counts.columns_proven) proven by the shaft test" k.log
    "$BIN/shade" r.rcv v.vpl c.cut --vis e.vis -o e.rad -q
    expect_error 2 "basis" "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o x.vis --basis full
    [ ! -e x.vis ]
}

# --groups all (the default) also matches a column against the slice's other groups' basis
# columns when its own group has none that matches; own is the paper's rule. Another parameter,
# another lineage, fewer columns traced fully; a bad value is refused.
test_groups_option_reaches_the_file() {
    run_with_and_without groups all own --groups own
    [ "$(json_get k.json metadata.columns_full)" -lt "$(json_get e.json metadata.columns_full)" ]
    expect_error 2 "groups" "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o x.vis --groups some
    [ ! -e x.vis ]
}

# --min-rows 8 (the default) samples and verifies at least 8 rows a column; 0 is the paper's
# ceil(alpha x rows) alone, one row each in these slices of at most 40 rows: fewer rays, and
# several times the wrong entries. Another parameter, another lineage; a bad value is refused.
test_min_rows_option_reaches_the_file() {
    make_inputs
    "$BIN/slice" r.rcv -o s.slc --size 40 -q
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 200 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o k.vis -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o e.vis --min-rows 0 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o full.vis --method full -q
    "$BIN/inspect" k.vis --json > k.json
    "$BIN/inspect" e.vis --json > e.json
    [ "$(json_get k.json parameters.min_rows)" = 8 ] && [ "$(json_get e.json parameters.min_rows)" = 0 ]
    [ "$(json_get k.json id)" != "$(json_get e.json id)" ]
    [ "$(json_get e.json metadata.rays_traced)" -lt "$(json_get k.json metadata.rays_traced)" ]
    "$BIN/inspect" --diff full.vis k.vis --json > dk.json
    "$BIN/inspect" --diff full.vis e.vis --json > de.json
    python3 -c "import json,sys; a=json.load(open('dk.json'))['mismatch_fraction']; b=json.load(open('de.json'))['mismatch_fraction']; sys.exit(0 if a < 0.005 and a * 3 < b else 1)" ||
        { echo "mismatch: min-rows 8 $(json_get dk.json mismatch_fraction), 0 $(json_get de.json mismatch_fraction)"; return 1; }
    expect_error 2 "min-rows" "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o x.vis --min-rows some
    [ ! -e x.vis ]
}

# --trace-rest 0.9 (the default): one slice of every receiver, whose columns hardly ever match,
# traces its columns fully once 64 were completed and at least 90 % of those were traced fully:
# its final alpha is 1, the file equals full visibility's (and is the same on 1, 2 and 3 threads),
# and the counters still add up. 0 keeps bamc's matches there (the paper); another parameter,
# another lineage; a bad value is refused.
test_trace_rest_of_a_slice_that_hardly_matches() {
    make_inputs
    "$BIN/slice" r.rcv -o one.slc --size 100000 -q
    "$BIN/cluster" v.vpl r.rcv one.slc -o c.cut --clusters 300 -q
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc c.cut -o t.vis -v 2> t.log
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc c.cut -o t1.vis --threads 1 -q
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc c.cut -o t3.vis --threads 3 -q
    cmp t.vis t1.vis && cmp t.vis t3.vis  # the same file on any thread count (its long columns split over the threads)
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc c.cut -o n.vis --trace-rest 0 -q
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc c.cut -o full.vis --method full -q
    "$BIN/inspect" t.vis --slices --json > ts.json
    "$BIN/inspect" n.vis --slices --json > ns.json
    [ "$(json_get ts.json slices.0.final_alpha)" = 1.0 ] || { echo "final alpha $(json_get ts.json slices.0.final_alpha)"; return 1; }
    python3 - ts.json ns.json <<'PY'
import json, sys
t, n = (json.load(open(f))["slices"][0] for f in sys.argv[1:])
for s in (t, n):
    assert s["rays_traced"] == s["rays_sampled"] + s["rays_verification"] + s["rays_full"], s
    assert s["columns_full"] + s["matches"] + s["columns_proven"] == s["cols"], s
assert t["matches"] < 64 and t["columns_full"] > n["columns_full"], (t, n)
assert n["final_alpha"] < 1 and n["matches"] > t["matches"], (t, n)
assert n["rays_traced"] < t["rays_traced"] <= t["entries"], (t, n)
# the file keeps the columns traced after giving up: 64 or more completed first, none without giving up
assert 0 < t["columns_traced_rest"] <= t["cols"] - t["columns_proven"] - 64, t
assert t["columns_traced_rest"] <= t["columns_full"] and n["columns_traced_rest"] == 0, (t, n)
PY
    # -v counts the slices that gave up and their columns traced so, as the file does (inspect's
    # counts and totals, and the --slices table's column)
    local rest; rest=$(json_get ts.json slices.0.columns_traced_rest)
    grep -qE "^complete-vis: slices that traced their rest fully \(--trace-rest 0.9\): 1, with $rest of the [0-9]+ columns traced fully$" t.log || { cat t.log; return 1; }
    "$BIN/inspect" t.vis --slices > ts.txt
    head -1 ts.txt | grep -qE " rest +alpha$" && awk 'NR == 3 { exit !($12 == '"$rest"' && $13 == "1.0000") }' ts.txt || { cat ts.txt; return 1; }
    "$BIN/inspect" --diff full.vis t.vis --json > d.json
    [ "$(json_get d.json mismatches)" = 0 ]
    "$BIN/inspect" t.vis --json > t.json
    "$BIN/inspect" n.vis --json > n.json
    [ "$(json_get t.json parameters.trace_rest)" = 0.9 ] && [ "$(json_get n.json parameters.trace_rest)" = 0.0 ]
    [ "$(json_get t.json id)" != "$(json_get n.json id)" ]
    [ "$(json_get t.json counts.slices_traced_rest)" = 1 ] && [ "$(json_get t.json counts.columns_traced_rest)" = "$rest" ]
    [ "$(json_get t.json metadata.columns_traced_rest)" = "$rest" ]
    [ "$(json_get n.json counts.slices_traced_rest)" = 0 ] && [ "$(json_get n.json counts.columns_traced_rest)" = 0 ]
    # the slices of 400 receivers match enough never to give up: the same file as with 0, but for the parameter
    "$BIN/cluster" v.vpl r.rcv s.slc -o c4.cut --clusters 300 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c4.cut -o t4.vis -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c4.cut -o n4.vis --trace-rest 0 -q
    "$BIN/inspect" t4.vis --slices > t4.txt
    "$BIN/inspect" n4.vis --slices > n4.txt
    cmp t4.txt n4.txt
    "$BIN/inspect" --diff n4.vis t4.vis --json > d4.json
    [ "$(json_get d4.json mismatches)" = 0 ]
    expect_error 2 "trace-rest" "$BIN/complete-vis" "$SCENE" r.rcv s.slc c4.cut -o x.vis --trace-rest 1.5
    [ ! -e x.vis ]
}

# --alpha above the default --omega raises omega with it when --omega is not given (--alpha 1:
# every row sampled, the file equal to full visibility's), and is refused below a given one.
test_alpha_above_the_default_omega() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 200 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o a1.vis --alpha 1 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o full.vis --method full -q
    "$BIN/inspect" a1.vis --json > a1.json
    [ "$(json_get a1.json parameters.omega)" = 1.0 ] && [ "$(json_get a1.json parameters.alpha)" = 1.0 ]
    "$BIN/inspect" --diff full.vis a1.vis --json > d.json
    [ "$(json_get d.json mismatches)" = 0 ]
    expect_error 2 "^complete-vis: error: --omega must be at least --alpha" "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o x.vis --alpha 0.5 --omega 0.3
    [ ! -e x.vis ]
}

# Completion that traces over two thirds of the entries (here one slice of every receiver) is
# told to the user with the slice size and the alternative; a run of slices of 400 is not.
test_warns_when_completion_traces_most_entries() {
    make_inputs
    "$BIN/slice" r.rcv -o one.slc --size 1000000 -q
    "$BIN/cluster" v.vpl r.rcv one.slc -o one.cut --clusters 200 -q
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc one.cut -o one.vis 2> one.log
    "$BIN/inspect" one.vis --json > one.json
    local n pct
    n=$("$BIN/inspect" one.slc --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["counts"]["receivers"])')
    pct=$(python3 -c "import json; print('%.1f' % (100 * json.load(open('one.json'))['counts']['sample_fraction']))")
    python3 -c "import sys; sys.exit(0 if float('$pct') > 200 / 3 else 1)"
    grep -q "^complete-vis: warning: bamc traced $pct % of the entries, where --method full is about as fast or faster; smaller slices (these hold $n receivers on average: slice --size)" one.log || { cat one.log; return 1; }
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc one.cut -o one.vis -q 2> q.log
    [ ! -s q.log ]
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc one.cut -o f.vis --method full 2> f.log
    ! grep -q "warning" f.log || return 1
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 200 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o s.vis 2> s.log
    ! grep -q "warning" s.log || return 1
}

# Options the chosen method does not read are named in one warning, and change nothing.
test_options_the_method_does_not_read_are_named() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 100 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o f.vis --method full -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o fx.vis --method full --alpha 0.1 --rate static --paper 2> fx.log
    cmp f.vis fx.vis
    [ "$(grep -c warning fx.log)" = 1 ]
    grep -q "^complete-vis: warning: --alpha, --rate, --paper are not read by --method full: ignored$" fx.log || { cat fx.log; return 1; }
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o g.vis --method gauss --alpha 0.1 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o gx.vis --method gauss --alpha 0.1 --shaft on 2> gx.log
    cmp g.vis gx.vis
    grep -q "^complete-vis: warning: --shaft is not read by --method gauss (it reads --alpha alone): ignored$" gx.log || { cat gx.log; return 1; }
    # what the method reads is not named
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o a.vis --method amc --alpha 0.1 --seed 3 --keep-mask 2> a.log
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o b.vis --alpha 0.1 --beta 0.05 --omega 0.5 --rate static --paper 2> b.log
    ! grep -q "not read" a.log b.log || { cat a.log b.log; return 1; }
}

# --shaft on (the default) proves columns visible with no ray traced; off is the paper's bamc.
test_shaft_option_reaches_the_file() {
    run_with_and_without shaft True False --shaft off
    mv k.vis on.vis && mv k.json on.json && mv k.log on.log && mv e.vis off.vis && mv e.json off.json
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o full.vis --method full -q
    [ "$(json_get on.json counts.columns_proven)" -gt 0 ] && [ "$(json_get off.json counts.columns_proven)" = 0 ]
    [ "$(json_get on.json metadata.columns_proven)" = "$(json_get on.json counts.columns_proven)" ]
    # proven columns cost no ray: fewer rays, and every column is traced fully, matched or proven
    [ "$(json_get on.json metadata.rays_traced)" -lt "$(json_get off.json metadata.rays_traced)" ]
    [ "$(( $(json_get on.json metadata.columns_full) + $(json_get on.json metadata.matches) + $(json_get on.json counts.columns_proven) ))" = "$(json_get on.json counts.columns)" ]
    grep -q "$(json_get on.json counts.columns_proven) proven by the shaft test" on.log
    grep -q "shaft tests [0-9.]* s, slice set-up [0-9.]* s, the rest [0-9.]* s)" on.log
    # the proofs are exact: on differs from full in no more entries than off does
    "$BIN/inspect" --diff full.vis on.vis --json > d_on.json
    "$BIN/inspect" --diff full.vis off.vis --json > d_off.json
    python3 -c "import json,sys; a=json.load(open('d_on.json'))['mismatch_fraction']; b=json.load(open('d_off.json'))['mismatch_fraction']; sys.exit(0 if a <= b * 1.5 + 1e-6 else 1)"
    expect_error 2 "shaft" "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o x.vis --shaft maybe
    [ ! -e x.vis ]
}

# --shaft auto (the default) is on in a scene of at most 8192 triangles (the Cornell box's 38) and
# off in a larger one (the modern hall's 31 247): the same file as the explicit choice, byte for
# byte, with the parameter and lineage recorded as decided, and -v saying which and why.
test_shaft_auto_follows_the_scene_size() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 200 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o auto.vis -v 2> auto.log
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o on.vis --shaft on -q
    cmp auto.vis on.vis
    grep -q "^complete-vis: --shaft auto: on (38 triangles, at most 8192)$" auto.log || { cat auto.log; return 1; }
    "$BIN/inspect" auto.vis --json > auto.json
    [ "$(json_get auto.json parameters.shaft)" = True ] && [ "$(json_get auto.json counts.columns_proven)" -gt 0 ]
    local hall="$ROOT/scenes/modern-hall/modern-hall.gltf"
    "$BIN/vplgen" "$hall" -o h.vpl --count 1500 -q
    "$BIN/receivergen" "$hall" -o h.rcv --width 32 --height 24 -q
    "$BIN/slice" h.rcv -o h.slc --size 400 -q
    "$BIN/cluster" h.vpl h.rcv h.slc -o h.cut --clusters 200 -q
    "$BIN/complete-vis" "$hall" h.rcv h.slc h.cut -o hauto.vis -v 2> hauto.log
    "$BIN/complete-vis" "$hall" h.rcv h.slc h.cut -o hoff.vis --shaft off -q
    "$BIN/complete-vis" "$hall" h.rcv h.slc h.cut -o hon.vis --shaft on -q
    cmp hauto.vis hoff.vis
    ! cmp -s hauto.vis hon.vis || return 1
    grep -q "^complete-vis: --shaft auto: off (31247 triangles, more than 8192)$" hauto.log || { cat hauto.log; return 1; }
    "$BIN/inspect" hauto.vis --json > hauto.json
    "$BIN/inspect" hon.vis --json > hon.json
    [ "$(json_get hauto.json parameters.shaft)" = False ] && [ "$(json_get hauto.json counts.columns_proven)" = 0 ]
    [ "$(json_get hon.json counts.columns_proven)" -gt 0 ]
    # other methods have no shaft test to decide
    "$BIN/complete-vis" "$hall" h.rcv h.slc h.cut -o hfull.vis --method full -v 2> hfull.log
    ! grep -q "shaft auto" hfull.log || return 1
}

test_shade_vsl_on_opencl_and_host() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 300 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o v.vis -q
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o cl.rad --vsl -v 2> log.txt
    grep -q "VSL radius: median" log.txt
    grep -q "kernel shadeLanesVsl" log.txt  # a CPU device: the lanes kernel
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o rows.rad --vsl --kernel rows -q
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o host.rad --vsl --device host -q
    "$BIN/shade" r.rcv v.vpl c.cut --vis v.vis -o point.rad -q
    "$BIN/inspect" cl.rad --json > cl.json
    "$BIN/inspect" point.rad --json > point.json
    [ "$(json_get cl.json parameters.vsl)" = True ] && [ "$(json_get point.json parameters.vsl)" = False ]
    [ "$(json_get cl.json id)" != "$(json_get point.json id)" ]  # another estimator, another lineage
    for f in cl rows host point; do "$BIN/combine" r.rcv $f.rad -o $f.exr -q; done
    idiff -q -fail 1e-4 -failrelative 1e-4 host.exr cl.exr || { idiff host.exr cl.exr; return 1; }
    idiff -q -fail 1e-4 -failrelative 1e-4 host.exr rows.exr || { idiff host.exr rows.exr; return 1; }
    # the Cornell box is diffuse: VSL changes it little (only cones reaching below the horizon)
    idiff -q -fail 0.05 -failrelative 0.05 -failpercent 1 point.exr cl.exr || { idiff point.exr cl.exr; return 1; }
}

# complete-vis reads only the receivers' points, a chunk at a time: from a pipe as from the
# file (the same visibility file), and a receiver stream cut short is refused with its offset
# and no output (formats_test checks the points reader's every error against the full reader's).
test_complete_vis_reads_receivers_from_a_pipe() {
    make_inputs
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 300 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o file.vis -q
    cat r.rcv | "$BIN/complete-vis" "$SCENE" - s.slc c.cut -o pipe.vis -q
    cmp file.vis pipe.vis
    head -c 100000 r.rcv | expect_error 1 "^complete-vis: error: <stdin>: offset [0-9]+: truncated" \
        "$BIN/complete-vis" "$SCENE" - s.slc c.cut -o cut.vis
    [ ! -e cut.vis ]
}
