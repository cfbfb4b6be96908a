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

test_changed_alpha_reruns_complete_vis_and_after() {
    render CLUSTERS=100 > log1 2>&1
    declare -A t0
    for f in cuts.cut vis.vis radiance.rad; do t0[$f]=$(mtime $f); done
    sleep 1.1
    render CLUSTERS=100 ALPHA=0.05 OMEGA=0.5 > log2 2>&1
    [ "$(mtime cuts.cut)" = "${t0[cuts.cut]}" ] || { echo "cluster reran for ALPHA"; return 1; }
    for f in vis.vis radiance.rad; do [ "$(mtime $f)" != "${t0[$f]}" ] || { echo "$f did not rerun"; return 1; }; done
    "$BIN/inspect" out/vis.vis --json > v.json
    python3 -c "import sys; a, o = map(float, sys.argv[1:]); assert abs(a - 0.05) < 1e-6 and abs(o - 0.5) < 1e-6" \
        "$(json_get v.json parameters.alpha)" "$(json_get v.json parameters.omega)"
    # METHOD=gauss goes through the same chain; an unknown method is refused before any work
    render CLUSTERS=100 METHOD=gauss > log3 2>&1
    "$BIN/inspect" out/vis.vis --json > g.json
    [ "$(json_get g.json parameters.method)" = gauss ]
    expect_exit 2 make --no-print-directory -s -C "$ROOT" -f pipelines/render.mk render BIN="$BIN" OUT="$PWD/bad" METHOD=nope
    contains "$ERR_TEXT" "METHOD=nope is not available"
    [ ! -e bad ]
    # a scene that is not there: named, before any work
    expect_exit 2 make --no-print-directory -s -C "$ROOT" -f pipelines/render.mk render BIN="$BIN" OUT="$PWD/bad" SCENE=no-such.gltf
    contains "$ERR_TEXT" "SCENE=no-such.gltf: no such file"
    [ ! -e bad ]
}

test_sweep_writes_one_row_per_method_and_cluster_count() {
    WIDTH=32 HEIGHT=24 VPLS=800 CLUSTERS="50 200" METHODS="full bamc" BIN="$BIN" "$ROOT/pipelines/sweep" "$ROOT/scenes/cornell-box.gltf" sw 2> log
    python3 - sw/sweep.csv <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert [(r["method"], r["clusters"]) for r in rows] == [("full", "50"), ("bamc", "50"), ("full", "200"), ("bamc", "200")], rows
for r in rows:
    assert float(r["seconds"]) >= float(r["seconds_complete_vis"]) > 0, r
    assert int(r["rays_traced"]) <= int(r["entries"]), r
    assert abs(float(r["sample_fraction"]) - int(r["rays_traced"]) / int(r["entries"])) < 1e-9, r
    if r["method"] == "full":
        assert float(r["sample_fraction"]) == 1.0 and float(r["mismatch_fraction"]) == 0.0, r
    else:
        assert float(r["sample_fraction"]) < 1.0 and float(r["mismatch_fraction"]) < 0.02, r
full = {r["clusters"]: float(r["rmse"]) for r in rows if r["method"] == "full"}
assert full["200"] < full["50"], full  # more clusters, closer to the reference
PY
    for f in reference full-50 bamc-50 full-200 bamc-200; do [ -s sw/images/$f.exr ]; done
    expect_exit 2 "$ROOT/pipelines/sweep" only-one-argument
    # CROP: a window of the image, the reference's too, named in the crop column
    WIDTH=32 HEIGHT=24 VPLS=800 CLUSTERS=50 METHODS=bamc CROP="4 6 16 12" BIN="$BIN" "$ROOT/pipelines/sweep" "$ROOT/scenes/cornell-box.gltf" cr 2> log2
    python3 - cr/sweep.csv <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert [(r["method"], r["crop"]) for r in rows] == [("bamc", "4 6 16 12")], rows
assert int(rows[0]["entries"]) <= 16 * 12 * 50 and 0 < float(rows[0]["rmse"]) < 0.05, rows
PY
    for f in reference bamc-50; do oiiotool --info "cr/images/$f.exr" | grep -qE "16 x +12," || { oiiotool --info "cr/images/$f.exr"; return 1; }; done
    grep -q "crop" sw/sweep.csv
}

# The classroom's sky (README "Environments and directional lights"): vplgen leaves distant
# lights (sky samples), and the image through every stage (cluster, complete-vis, the OpenCL
# shade) agrees with the brute-force reference over the same VPLs: RMSE 0.028 measured at 1000
# clusters of 4000 VPLs, 0.079 when shade drops the distant lights' own light. Without its sky the
# same scene's reference has under 60 % of the light (about 40 % measured).
test_classroom_sky_lights_the_room_through_every_stage() {
    local scene=scenes/classroom/classroom.gltf
    render SCENE=$scene VPLS=4000 CLUSTERS=1000 > log1 2>&1
    ! grep -q "not rendered" log1 || { echo "the classroom's sky is not rendered:"; cat log1; return 1; }
    "$BIN/inspect" out/vpls.vpl --json > v.json
    python3 -c "import sys; assert int(sys.argv[1]) > 1000, sys.argv[1]" "$(json_get v.json counts.by_kind.distant)"
    OUTDIR=ref render SCENE=$scene VPLS=4000 METHOD=reference > log2 2>&1
    "$ROOT/pipelines/compare" out/image.exr ref/image.exr --json > c.json
    python3 -c "import sys; assert float(sys.argv[1]) < 0.05, sys.argv[1]" "$(json_get c.json rmse)"
    # The scene without its environment (the scene's extras dropped), textures beside it.
    mkdir nosky
    cp -r "$ROOT/scenes/classroom/." nosky/
    python3 - nosky/classroom.gltf <<'PY'
import json, sys
g = json.load(open(sys.argv[1]))
del g["scenes"][0]["extras"]
json.dump(g, open(sys.argv[1], "w"))
PY
    OUTDIR=dark render SCENE="$PWD/nosky/classroom.gltf" VPLS=4000 METHOD=reference > log3 2>&1
    mean() { oiiotool --stats "$1" | sed -n 's/.*Stats Avg: *//p' | awk '{ print ($1 + $2 + $3) / 3 }'; }
    python3 -c "import sys; sky, dark = map(float, sys.argv[1:]); assert sky > 1.7 * dark, (sky, dark)" "$(mean ref/image.exr)" "$(mean dark/image.exr)"
}

# Outdoors (README "Environments and directional lights"): a box on the ground under a
# directional sun at 45 degrees and a constant blue sky; small enough for the shaft test, which
# proves distant lights' columns too. bamc's
# image through every stage agrees with the brute-force reference over the same VPLs (RMSE 0.0037
# measured), and its visibility with full visibility's, the box's shadow included.
# A room lit by a ceiling lamp behind a grille: an alpha-masked sheet (a 4 x 4 checker of holes)
# just under the lamp. Light reaches the room through the holes only, in every stage.
grille_scene() {  # grille_scene FILE ALPHAMODE
    oiiotool --pattern checker:width=4:height=4:color1=1,1,1,1:color2=1,1,1,0 16x16 4 -d uint8 -o grille.png
    python3 - "$1" "$2" <<'PY'
import base64, json, struct, sys
pos, uv, mats = [], [], []
def quad(m, a, b, c, d, t=((0, 0), (0, 0), (0, 0), (0, 0))):
    pos.extend([(m, p) for p in (a, b, c, a, c, d)]); uv.extend([t[0], t[1], t[2], t[0], t[2], t[3]])
for f in [((0, 0, 0), (4, 0, 0), (4, 0, 4), (0, 0, 4)), ((0, 4, 0), (0, 4, 4), (4, 4, 4), (4, 4, 0)),
          ((0, 0, 0), (0, 0, 4), (0, 4, 4), (0, 4, 0)), ((4, 0, 0), (4, 4, 0), (4, 4, 4), (4, 0, 4)),
          ((0, 0, 0), (0, 4, 0), (4, 4, 0), (4, 0, 0))]: quad(0, *f)
quad(1, (1.5, 3.99, 1.5), (2.5, 3.99, 1.5), (2.5, 3.99, 2.5), (1.5, 3.99, 2.5))  # the lamp, facing down
quad(2, (1, 3.7, 1), (3, 3.7, 1), (3, 3.7, 3), (1, 3.7, 3), ((0, 0), (1, 0), (1, 1), (0, 1)))  # the grille
buf, views, acc = b"", [], []
for m in range(3):
    p = [q for k, q in pos if k == m]; t = [uv[i] for i, (k, _) in enumerate(pos) if k == m]
    for data, n, typ in ((b"".join(struct.pack("<3f", *v) for v in p), len(p), "VEC3"), (b"".join(struct.pack("<2f", *v) for v in t), len(t), "VEC2")):
        views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(data)}); acc.append({"bufferView": len(views) - 1, "componentType": 5126, "count": n, "type": typ})
        if typ == "VEC3": acc[-1].update({"min": [min(v[i] for v in p) for i in range(3)], "max": [max(v[i] for v in p) for i in range(3)]})
        buf += data
grille = {"pbrMetallicRoughness": {"baseColorFactor": [0.7, 0.7, 0.7, 1], "baseColorTexture": {"index": 0}, "metallicFactor": 0}, "doubleSided": True}
if sys.argv[2] != "OPAQUE": grille["alphaMode"] = sys.argv[2]
g = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1, 2, 3]}],
     "nodes": [{"mesh": m} for m in range(3)] + [{"camera": 0, "translation": [2, 1.2, 7.5]}],
     "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "aspectRatio": 1.333, "znear": 0.01}}],
     "meshes": [{"primitives": [{"attributes": {"POSITION": 2 * m, "TEXCOORD_0": 2 * m + 1}, "material": m}]} for m in range(3)],
     "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.6, 0.6, 1], "metallicFactor": 0}},
                   {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0}, "emissiveFactor": [1, 1, 1],
                    "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 20}}}, grille],
     "textures": [{"source": 0}], "images": [{"uri": "grille.png"}], "accessors": acc, "bufferViews": views,
     "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}]}
json.dump(g, open(sys.argv[1], "w"))
PY
}

test_grille_lets_light_through_its_holes_in_every_stage() {
    grille_scene grille.gltf MASK
    grille_scene closed.gltf OPAQUE
    render SCENE="$PWD/grille.gltf" WIDTH=48 HEIGHT=36 VPLS=4000 CLUSTERS=300 > log1 2>&1
    OUTDIR=ref render SCENE="$PWD/grille.gltf" WIDTH=48 HEIGHT=36 VPLS=4000 METHOD=reference > log2 2>&1
    OUTDIR=closed render SCENE="$PWD/closed.gltf" WIDTH=48 HEIGHT=36 VPLS=4000 METHOD=reference > log3 2>&1
    # bamc (the shaft test on: a small scene) through every stage against the reference
    "$ROOT/pipelines/compare" out/image.exr ref/image.exr --json > c.json
    python3 -c "import sys; assert float(sys.argv[1]) < 0.02, sys.argv[1]" "$(json_get c.json rmse)"
    "$BIN/complete-vis" "$PWD/grille.gltf" out/receivers.rcv out/slices.slc out/cuts.cut -o full.vis --method full -q
    "$BIN/inspect" --diff out/vis.vis full.vis --json > d.json
    python3 -c "import sys; assert float(sys.argv[1]) < 0.01, sys.argv[1]" "$(json_get d.json mismatch_fraction)"
    # Every row traced but those the shaft test proves: its proofs alone, none wrong
    "$BIN/complete-vis" "$PWD/grille.gltf" out/receivers.rcv out/slices.slc out/cuts.cut -o proofs.vis --alpha 1 --shaft on -v 2> p.log
    python3 -c "import re, sys; n = int(re.search(r'(\d+) proven by the shaft test', open(sys.argv[1]).read()).group(1)); assert n > 1000, n" p.log
    "$BIN/inspect" --diff proofs.vis full.vis --json > p.json
    [ "$(json_get p.json mismatch_fraction)" = 0.0 ] || { cat p.json; return 1; }
    # The closed grille lets no direct light through: the room is far darker; with the holes,
    # about half the lamp's light gets through (bounces off the grille's top add a little)
    python3 - ref/image.exr closed/image.exr <<'PY'
import subprocess, sys
def mean(f):
    out = subprocess.run(["oiiotool", "--stats", f], capture_output=True, text=True, check=True).stdout
    return sum(float(x) for x in out.split("Stats Avg:")[1].split("(float)")[0].split()[:3]) / 3
a, b = mean(sys.argv[1]), mean(sys.argv[2])
assert a > 2.5 * b, (a, b)
PY
}

test_sun_and_sky_outdoors_through_every_stage() {
    python3 - sun.gltf <<'PY'
import base64, json, struct, sys
tris = []
def quad(a, b, c, d): tris.extend([a, b, c, a, c, d])
quad((-10, 0, -10), (-10, 0, 10), (10, 0, 10), (10, 0, -10))
P = [(x, y, z) for z in (-1, 1) for y in (0, 2) for x in (-1, 1)]
for f in [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]: quad(*[P[i] for i in f])
buf = b"".join(struct.pack("<3f", *v) for v in tris)
g = {"asset": {"version": "2.0"}, "scene": 0, "extensionsUsed": ["KHR_lights_punctual"],
     "extensions": {"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": 3, "color": [1, 0.9, 0.8]}]}},
     "scenes": [{"nodes": [0, 1, 2], "extras": {"yocto_environments": [{"emission": [0.2, 0.3, 0.5]}]}}],
     "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0, 6, 9], "rotation": [-0.2588190, 0, 0, 0.9659258]},
               {"rotation": [-0.3535534, 0.3535534, 0.1464466, 0.8535534], "extensions": {"KHR_lights_punctual": {"light": 0}}}],
     "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "aspectRatio": 1.333, "znear": 0.01}}],
     "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
     "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.6, 0.6, 1], "metallicFactor": 0, "roughnessFactor": 1},
                    "doubleSided": True}],
     "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(tris), "type": "VEC3", "min": [-10, 0, -10], "max": [10, 2, 10]}],
     "bufferViews": [{"buffer": 0, "byteLength": len(buf)}],
     "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}]}
json.dump(g, open(sys.argv[1], "w"))
PY
    render SCENE="$PWD/sun.gltf" WIDTH=64 HEIGHT=48 VPLS=4000 CLUSTERS=300 > log1 2>&1
    # bamc again with -v: the same file, with the shaft test on (12 + 2 triangles) and columns proven
    "$BIN/complete-vis" "$PWD/sun.gltf" out/receivers.rcv out/slices.slc out/cuts.cut -o again.vis -v 2> v.log
    cmp again.vis out/vis.vis
    grep -q "shaft auto: on" v.log || { cat v.log; return 1; }
    python3 -c "import re, sys; n = int(re.search(r'(\d+) proven by the shaft test', open(sys.argv[1]).read()).group(1)); assert n > 100, n" v.log
    OUTDIR=ref render SCENE="$PWD/sun.gltf" WIDTH=64 HEIGHT=48 VPLS=4000 METHOD=reference > log2 2>&1
    "$ROOT/pipelines/compare" out/image.exr ref/image.exr --json > c.json
    python3 -c "import sys; assert float(sys.argv[1]) < 0.01, sys.argv[1]" "$(json_get c.json rmse)"
    "$BIN/complete-vis" "$PWD/sun.gltf" out/receivers.rcv out/slices.slc out/cuts.cut -o full.vis --method full -q
    "$BIN/inspect" --diff out/vis.vis full.vis --json > d.json
    python3 -c "import sys; assert float(sys.argv[1]) < 0.005, sys.argv[1]" "$(json_get d.json mismatch_fraction)"
    "$BIN/inspect" out/vpls.vpl --json > v.json
    python3 -c "import sys; assert int(sys.argv[1]) > 500, sys.argv[1]" "$(json_get v.json counts.by_kind.distant)"
}

# The Cornell box seen through an orthographic camera (its only one, named "elevation"): the
# box's front fills the view's height and 556 of its 747 units across, so about a quarter of
# the receivers look past the box's sides (background); the pipeline renders it like any other
# and bamc stays within RMSE 0.02 of the reference.
test_orthographic_camera_through_every_stage() {
    python3 - "$ROOT/scenes/cornell-box.gltf" ortho.gltf <<'PY'
import json, sys
g = json.load(open(sys.argv[1]))
g["cameras"] = [{"type": "orthographic", "orthographic": {"xmag": 373.3, "ymag": 280, "znear": 10, "zfar": 2800}}]
for n in g["nodes"]:
    if "camera" in n: n["name"] = "elevation"
json.dump(g, open(sys.argv[2], "w"))
PY
    render SCENE="$PWD/ortho.gltf" WIDTH=64 HEIGHT=48 VPLS=4000 CLUSTERS=300 > log1 2>&1 || { cat log1; return 1; }
    OUTDIR=ref render SCENE="$PWD/ortho.gltf" WIDTH=64 HEIGHT=48 VPLS=4000 METHOD=reference > log2 2>&1 || { cat log2; return 1; }
    "$BIN/inspect" out/receivers.rcv --json > r.json
    python3 - r.json <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert d["parameters"]["camera"] == "elevation", d["parameters"]
share = d["counts"]["background"] / d["counts"]["receivers"]
assert 0.2 < share < 0.3, share  # (747 - 556) / 747 = 0.256 of the columns miss the box
PY
    "$ROOT/pipelines/compare" out/image.exr ref/image.exr --json > c.json
    python3 -c "import sys; assert float(sys.argv[1]) < 0.02, sys.argv[1]" "$(json_get c.json rmse)"
    # a camera asked for by a name none has: the names there are listed
    expect_error 1 "no camera named 'front' \(cameras: 'elevation'\)" "$BIN/receivergen" ortho.gltf -o x.rcv --camera front
    [ ! -e x.rcv ]
}

# CROP= (receivergen --crop): a window of the image through every stage. Its receivers are the
# whole image's there, so the reference of the crop is the whole reference's window to the bit;
# the EXR keeps the window's place (its data window in the whole display window), and
# inspect --compare takes the whole reference's pixels there. bamc's crop agrees with its
# reference; a changed crop reruns everything after receivergen; a window outside the image is
# refused with no file.
test_crop_renders_a_window_of_the_image() {
    OUTDIR=whole render METHOD=reference > log1 2>&1 || { cat log1; return 1; }
    OUTDIR=part render METHOD=reference CROP="9 4 17 13" > log2 2>&1 || { cat log2; return 1; }
    "$BIN/inspect" part/receivers.rcv --json > r.json
    [ "$(json_get r.json counts.receivers)" = $((17 * 13 * 4)) ]
    [ "$(json_get r.json metadata.crop)" = '{"frame_height": 30, "frame_width": 40, "x": 9, "y": 4}' ]
    [ "$(json_get r.json parameters.crop)" = '[9, 4, 17, 13]' ]
    oiiotool --info -v part/image.exr > info.txt
    grep -q "pixel data origin: x=9, y=4" info.txt || { cat info.txt; return 1; }
    grep -q "full/display size: 40 x 30" info.txt || { cat info.txt; return 1; }
    "$BIN/inspect" --compare part/image.exr whole/image.exr --json > c.json
    [ "$(json_get c.json width)" = 17 ]
    [ "$(json_get c.json height)" = 13 ]
    [ "$(json_get c.json max_error)" = 0.0 ] || { cat c.json; return 1; }
    [ "$(json_get c.json window)" = '{"frame_height": 30, "frame_width": 40, "x": 9, "y": 4}' ]
    # the other way round, or against a crop elsewhere: refused, naming both
    expect_error 1 "part/image.exr: is 17x13, whole/image.exr is 40x30" "$BIN/inspect" --compare whole/image.exr part/image.exr
    OUTDIR=elsewhere render METHOD=reference CROP="0 0 8 8" > log3 2>&1
    expect_error 1 "elsewhere/image.exr: does not hold all of part/image.exr's window \(17x13 at 9, 4\)" \
        "$BIN/inspect" --compare part/image.exr elsewhere/image.exr
    # bamc on the crop against its reference
    OUTDIR=part render CROP="9 4 17 13" CLUSTERS=200 > log4 2>&1 || { cat log4; return 1; }
    "$BIN/inspect" --compare part/image.exr whole/image.exr --json > b.json
    python3 -c "import sys; assert 0 < float(sys.argv[1]) < 0.02, sys.argv[1]" "$(json_get b.json rmse)"
    # a changed crop reruns receivergen and what follows, not vplgen
    local v0 r0
    v0=$(stat -c %.Y part/vpls.vpl) r0=$(stat -c %.Y part/receivers.rcv)
    sleep 1.1
    OUTDIR=part render CROP="9 4 17 12" CLUSTERS=200 > log5 2>&1 || { cat log5; return 1; }
    [ "$(stat -c %.Y part/vpls.vpl)" = "$v0" ] || { echo "vplgen reran for CROP"; return 1; }
    [ "$(stat -c %.Y part/receivers.rcv)" != "$r0" ] || { echo "receivergen did not rerun"; return 1; }
    oiiotool --info part/image.exr | grep -qE "17 x +12, 3 channel" || { oiiotool --info part/image.exr; return 1; }
    expect_error 2 "--crop 30 4 17 13 does not lie inside the 40 x 30 image" \
        "$BIN/receivergen" "$ROOT/scenes/cornell-box.gltf" -o bad.rcv --width 40 --height 30 --crop 30 4 17 13
    expect_error 2 "--crop 0 0 0 5 does not lie inside" "$BIN/receivergen" "$ROOT/scenes/cornell-box.gltf" -o bad.rcv --width 40 --crop 0 0 0 5
    expect_error 2 "--crop: At least 4 required" "$BIN/receivergen" "$ROOT/scenes/cornell-box.gltf" -o bad.rcv --crop 1 2 3
    [ ! -e bad.rcv ]
}
