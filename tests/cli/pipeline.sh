# The brute-force pipeline through the programs: determinism, lineage checks, inspect, golden image.

SCENE="$ROOT/scenes/cornell-box.gltf"

# run_pipeline DIR THREADS: the Cornell box at 64 x 48, brute force.
run_pipeline() {
    mkdir -p "$1"
    "$BIN/vplgen" "$SCENE" -o "$1/vpls.vpl" --count 2000 --threads "$2" -q
    "$BIN/receivergen" "$SCENE" -o "$1/receivers.rcv" --width 64 --height 48 --threads "$2" -q
    "$BIN/reference" "$SCENE" "$1/vpls.vpl" "$1/receivers.rcv" -o "$1/radiance.rad" --threads "$2" -q
    "$BIN/combine" "$1/receivers.rcv" "$1/radiance.rad" -o "$1/image.exr" --png "$1/image.png" -q
}

# 5 threads: more than the test machine's cores, so the work is split and scheduled otherwise.
test_cornell_byte_identical_on_1_2_and_5_threads() {
    run_pipeline one 1
    for t in 2 5; do
        run_pipeline t$t $t
        for f in vpls.vpl receivers.rcv radiance.rad image.exr image.png; do
            cmp one/$f t$t/$f || { echo "$f differs between 1 and $t threads"; return 1; }
        done
    done
    run_pipeline again 2
    for f in vpls.vpl receivers.rcv radiance.rad image.exr; do cmp one/$f again/$f; done
}

test_cornell_matches_golden_image() {
    run_pipeline g 2
    # Tolerance: the golden image was made by this pipeline; any change of the estimator,
    # sampling or BSDF moves pixels by far more than 1e-3. Regenerate: tests/golden/regenerate.
    local rc=0
    idiff -q -fail 1e-3 -failpercent 0 -warn 1e-4 "$ROOT/tests/golden/cornell-64x48.exr" g/image.exr || rc=$?
    if [ "$rc" -gt 1 ]; then  # idiff: 0 identical, 1 within the warning level, 2 failed
        idiff -fail 1e-3 -o diff.exr "$ROOT/tests/golden/cornell-64x48.exr" g/image.exr || true
        echo "differs from tests/golden/cornell-64x48.exr"; return 1
    fi
}

test_stdout_and_stdin_streams() {
    "$BIN/vplgen" "$SCENE" -o - --count 500 -q > piped.vpl
    "$BIN/vplgen" "$SCENE" -o file.vpl --count 500 -q
    cmp piped.vpl file.vpl
    cat file.vpl | "$BIN/inspect" - > from-stdin.txt
    grep -q "kind        vpls" from-stdin.txt
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 16 --height 12 -q
    "$BIN/vplgen" "$SCENE" -o - --count 200 -q | "$BIN/reference" "$SCENE" - r.rcv -o - -q | "$BIN/combine" r.rcv - -o p.exr -q
    [ -s p.exr ]
}

test_inspect_json_has_the_contract_keys() {
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 300 --seed 9 -q
    "$BIN/inspect" v.vpl --json > v.json
    for k in kind version id inputs parameters counts metadata; do json_get v.json $k > /dev/null; done
    [ "$(json_get v.json kind)" = vpls ]
    [ "$(json_get v.json parameters.seed)" = 9 ]
    [ "$(json_get v.json counts.vpls)" = 300 ]
    [ "$(json_get v.json inputs.0.kind)" = scene ]
    "$BIN/inspect" v.vpl > v.txt
    grep -q "seed = 9" v.txt
}

test_wrong_kind_given_to_a_stage() {
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 100 -q
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 8 --height 6 -q
    expect_error 1 "^reference: error: v.vpl: offset 8: wrong kind: this is a vpls file, expected receivers$" \
        "$BIN/reference" "$SCENE" v.vpl v.vpl -o x.rad
    [ ! -e x.rad ]
    expect_error 1 "^combine: error: v.vpl: offset 8: wrong kind" "$BIN/combine" r.rcv v.vpl -o x.exr
    [ ! -e x.exr ]
}

test_inputs_of_another_scene_are_refused() {
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 100 -q
    "$BIN/receivergen" "$ROOT/scenes/modern-hall/modern-hall.gltf" -o hall.rcv --width 8 --height 8 -q
    expect_error 1 "^reference: error: hall.rcv: not made from .*cornell-box.gltf \(its scene: .*rerun receivergen" \
        "$BIN/reference" "$SCENE" v.vpl hall.rcv -o x.rad
    [ ! -e x.rad ]
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 8 --height 6 -q
    "$BIN/receivergen" "$SCENE" -o r2.rcv --width 8 --height 6 --spp 1 -q
    "$BIN/reference" "$SCENE" v.vpl r.rcv -o rad.rad -q
    expect_error 1 "^combine: error: rad.rad: not made from r2.rcv \(its receivers: " "$BIN/combine" r2.rcv rad.rad -o x.exr
    [ ! -e x.exr ]
}

test_truncated_file_is_refused_by_a_stage() {
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 8 --height 6 -q
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 100 -q
    head -c 2000 v.vpl > cut.vpl
    expect_error 1 "^reference: error: cut.vpl: offset [0-9]+: truncated" "$BIN/reference" "$SCENE" cut.vpl r.rcv -o x.rad
    [ ! -e x.rad ]
}

# combine --aovs: the receivers' attributes as further EXR channels beside the same R, G, B; the
# coverage and the rest are 0 on a background pixel; on the floor's and the ceiling's, coverage
# 1, their normals, and an albedo of theirs; from stdin too.
test_combine_aovs_write_the_receivers_attributes() {
    run_pipeline a 2
    "$BIN/combine" a/receivers.rcv a/radiance.rad -o aov.exr --aovs -q
    oiiotool --info -v aov.exr > info.txt
    for c in R G B albedo.R albedo.G albedo.B N.X N.Y N.Z P.X P.Y P.Z emission.R emission.G emission.B coverage; do
        grep -qE "channel list:.*(^| |,)$c(,|$)" info.txt || { echo "no channel $c"; cat info.txt; return 1; }
    done
    "$BIN/inspect" --compare aov.exr a/image.exr --json > c.json
    [ "$(json_get c.json max_error)" = 0.0 ] || { cat c.json; return 1; }
    python3 - aov.exr <<'PY'
import subprocess, sys
# pixel (32, 46) sees the floor, (32, 2) the ceiling, (0, 0) past the box's open front
def px(x, y, ch):
    out = subprocess.run(["oiiotool", sys.argv[1], "--ch", ch, "--cut", f"1x1+{x}+{y}", "--printstats"], capture_output=True, text=True).stdout
    return [float(v) for v in next(l for l in out.splitlines() if "Stats Avg" in l).split(":")[1].split()[:-1]]
assert px(0, 0, "coverage,N.X,N.Y,N.Z,P.X,albedo.R") == [0.0] * 6, px(0, 0, "coverage,N.X,N.Y,N.Z,P.X,albedo.R")
for (x, y), ny in (((32, 46), 1.0), ((32, 2), -1.0)):
    assert px(x, y, "coverage") == [1.0], (x, y, px(x, y, "coverage"))
    n = px(x, y, "N.X,N.Y,N.Z")
    assert abs(n[0]) < 1e-5 and abs(n[1] - ny) < 1e-5 and abs(n[2]) < 1e-5, (x, y, n)
    assert 0.5 < px(x, y, "albedo.R")[0] < 1, px(x, y, "albedo.R")  # the white walls' measured albedo
PY
    cat a/receivers.rcv | "$BIN/combine" - a/radiance.rad -o piped.exr --aovs -q
    cmp aov.exr piped.exr
}

# The image writers take the names they can write, and a name they cannot is refused before any
# work, with nothing written: combine's EXR must be .exr, its PNG (and inspect's 8-bit images)
# .png, .jpg, .bmp or .tga; inspect --diff-image either. JPEG, BMP and TGA are written too.
test_image_outputs_are_named_for_their_format() {
    run_pipeline a 2
    expect_error 2 "x.tif: an EXR image's name must end in .exr" "$BIN/combine" a/receivers.rcv a/radiance.rad -o x.tif
    expect_error 2 "x.gif: an 8-bit image's name must end in .png, .jpg, .bmp or .tga" \
        "$BIN/combine" a/receivers.rcv a/radiance.rad -o x.exr --png x.gif
    expect_error 2 "d.webp: an image's name must end in .exr, .png, .jpg, .bmp or .tga" \
        "$BIN/inspect" --compare a/image.exr a/image.exr --diff-image d.webp
    [ -z "$(ls x.* d.* 2>/dev/null)" ] || { ls; return 1; }
    for e in jpg bmp tga; do
        "$BIN/combine" a/receivers.rcv a/radiance.rad -o x.exr --png "x.$e" -q
        "$BIN/inspect" "x.$e" --json > i.json
        [ "$(json_get i.json width)" = 64 ] || { cat i.json; return 1; }
    done
    "$BIN/inspect" --compare x.bmp a/image.png --json > c.json
    [ "$(json_get c.json max_error)" = 0.0 ] || { cat c.json; return 1; }
}

# pipelines/mask-grille (bench-vis's masked scene): a grille of one solid cell is an opaque
# panel, one of 8 x 8 cells lets light through its holes. On the floor in front of the boxes
# (the image's bottom rows, oiiotool's mean), brute force: the box, then the grille of holes
# (about 0.6 of it), then the solid panel (about 0.13), by clear margins; the file names its
# masked material; a bad input is refused with one line and no output.
test_mask_grille_lets_light_through_its_holes() {
    "$ROOT/pipelines/mask-grille" "$SCENE" holes.gltf 8
    "$ROOT/pipelines/mask-grille" "$SCENE" solid.gltf 1
    grep -q '"alphaMode": "MASK"' holes.gltf
    local s n
    for s in "$SCENE" holes.gltf solid.gltf; do
        n=$(basename "$s" .gltf)
        "$BIN/vplgen" "$s" -o $n.vpl --count 1000 -q
        "$BIN/receivergen" "$s" -o $n.rcv --width 80 --height 60 --spp 1 -q
        "$BIN/reference" "$s" $n.vpl $n.rcv -o $n.rad -q
        "$BIN/combine" $n.rcv $n.rad -o $n.exr -q
        oiiotool $n.exr --cut 80x8+0+52 --printstats > $n.stats
        grep 'Stats Avg' $n.stats | awk '{ print $3 + $4 + $5 }' > $n.floor
    done
    python3 - <<'PY'
m = {n: float(open(n + ".floor").read()) for n in ("cornell-box", "holes", "solid")}
print(m)
assert m["cornell-box"] > 1.3 * m["holes"], m
assert m["holes"] > 3 * m["solid"], m
assert m["solid"] > 0, m
PY
    if "$ROOT/pipelines/mask-grille" no-such.gltf out.gltf 2> err.txt; then echo "accepted a missing file"; return 1; fi
    grep -q "^mask-grille: error: no-such.gltf" err.txt && [ "$(wc -l < err.txt)" = 1 ] && [ ! -e out.gltf ]
}
