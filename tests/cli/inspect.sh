# inspect's exports (--ply, --png, --heatmap), its histogram of slice sample fractions, and
# image comparison (--compare, pipelines/compare).

SCENE="$ROOT/scenes/cornell-box.gltf"

# small_pipeline SLICE_SIZE [complete-vis options]: VPLs, receivers, slices, cuts, visibility at 48 x 36.
small_pipeline() {
    local size=$1; shift
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 3000 -q
    "$BIN/receivergen" "$SCENE" -o r.rcv --width 48 --height 36 --spp 1 -q
    "$BIN/slice" r.rcv -o s.slc --size "$size" -q
    "$BIN/cluster" v.vpl r.rcv s.slc -o c.cut --clusters 300 -q
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o vis.vis -q "$@"
}

# ply_check FILE: prints "points distinct_colours" after checking the header and the size.
ply_check() {
    python3 - "$1" <<'PY'
import struct, sys
data = open(sys.argv[1], "rb").read()
end = data.index(b"end_header\n") + len(b"end_header\n")
head = data[:end].decode()
assert head.startswith("ply\nformat binary_little_endian 1.0\n"), head
n = int([l for l in head.split("\n") if l.startswith("element vertex")][0].split()[2])
assert len(data) == end + n * 27, (len(data), end, n)
colours = set()
for k in range(n):
    x, y, z, nx, ny, nz, r, g, b = struct.unpack_from("<6f3B", data, end + 27 * k)
    assert abs(nx * nx + ny * ny + nz * nz - 1) < 1e-3 or (nx, ny, nz) == (0, 0, 0)
    colours.add((r, g, b))
print(n, len(colours))
PY
}

test_ply_of_vpls_has_one_point_per_vpl() {
    "$BIN/vplgen" "$SCENE" -o v.vpl --count 700 -q
    "$BIN/inspect" v.vpl --ply v.ply -q
    read -r n colours < <(ply_check v.ply)
    [ "$n" = 700 ] || { echo "$n points for 700 VPLs"; return 1; }
    [ "$colours" -gt 1 ]  # coloured by power: emitter and bounce VPLs differ
}

# Distant lights (README "Environments and directional lights") lie 1e4 scene radii out; the PLY
# draws them on one sphere around the other VPLs instead, 1.5 x their bounds' half-diagonal from
# their bounds' centre. The Cornell box (0-560 on every axis) under a sky: every point outside
# the box is on that sphere, and there are as many as distant lights.
test_ply_draws_distant_lights_on_a_sphere_around_the_rest() {
    python3 - "$SCENE" sky.gltf <<'PY'
import json, sys
g = json.load(open(sys.argv[1]))
g["scenes"][g.get("scene", 0)]["extras"] = {"yocto_environments": [{"emission": [1, 1, 1]}]}
json.dump(g, open(sys.argv[2], "w"))
PY
    "$BIN/vplgen" sky.gltf -o v.vpl --count 3000 -q
    "$BIN/inspect" v.vpl --json > v.json
    "$BIN/inspect" v.vpl --ply v.ply -q
    read -r n _ < <(ply_check v.ply)
    [ "$n" = 3000 ]
    python3 - v.ply "$(json_get v.json counts.by_kind.distant)" <<'PY'
import math, struct, sys
data = open(sys.argv[1], "rb").read()
end = data.index(b"end_header\n") + len(b"end_header\n")
n = (len(data) - end) // 27
pts = [struct.unpack_from("<3f", data, end + 27 * k) for k in range(n)]
distant = int(sys.argv[2])
assert distant > 100, distant
inside = [p for p in pts if all(-1 <= c <= 561 for c in p)]
outside = [p for p in pts if not all(-1 <= c <= 561 for c in p)]
assert len(outside) == distant, (len(outside), distant)
lo = [min(p[c] for p in inside) for c in range(3)]
hi = [max(p[c] for p in inside) for c in range(3)]
centre = [(a + b) / 2 for a, b in zip(lo, hi)]
radius = 1.5 * math.dist(lo, hi) / 2
for p in outside:
    assert abs(math.dist(p, centre) / radius - 1) < 1e-4, (p, centre, radius)
PY
}

test_ply_of_receivers_is_coloured_per_slice() {
    small_pipeline 300
    "$BIN/inspect" r.rcv s.slc --ply r.ply -q
    "$BIN/inspect" s.slc --json > s.json
    read -r n colours < <(ply_check r.ply)
    [ "$n" = "$(json_get s.json counts.receivers)" ] || { echo "$n points, $(json_get s.json counts.receivers) sliced receivers"; return 1; }
    [ "$colours" = "$(json_get s.json counts.slices)" ] || { echo "$colours colours for $(json_get s.json counts.slices) slices"; return 1; }
    # without slices: every non-background receiver, coloured by albedo
    "$BIN/inspect" r.rcv --ply all.ply -q
    "$BIN/inspect" r.rcv --json > r.json
    read -r n2 _ < <(ply_check all.ply)
    [ "$n2" = $(( $(json_get r.json counts.receivers) - $(json_get r.json counts.background) )) ]
}

# One slice's lightcut: every VPL once (a cut partitions the tree's VPLs), coloured by its
# cluster, the cluster's representative at full brightness and the rest at half: as many
# full-brightness points as clusters. Refusals: no VPL file, other VPLs, no --slice, a slice
# past the file's.
test_ply_of_a_slice_cut_colours_each_vpl_by_its_cluster() {
    small_pipeline 300
    "$BIN/inspect" c.cut v.vpl --slice 2 --ply cut.ply --json > p.json
    [ "$(json_get p.json clusters)" = 300 ] && [ "$(json_get p.json slice)" = 2 ] || { cat p.json; return 1; }
    read -r n colours < <(ply_check cut.ply)
    [ "$n" = 3000 ] || { echo "$n points for 3000 VPLs"; return 1; }
    python3 - cut.ply v.ply <<'PY'
import struct, sys
data = open(sys.argv[1], "rb").read()
end = data.index(b"end_header\n") + len(b"end_header\n")
n = (len(data) - end) // 27
points = [struct.unpack_from("<6f3B", data, end + 27 * k) for k in range(n)]
full = [p for p in points if max(p[6:]) == 255]
half = [p for p in points if max(p[6:]) <= 128]
assert len(full) == 300, len(full)  # one representative per cluster
assert len(full) + len(half) == n, (len(full), len(half), n)
assert len({p[:3] for p in points}) > 2900  # the VPLs' own positions, each once (a few coincide)
PY
    expect_error 2 "needs its VPL file" "$BIN/inspect" c.cut --slice 2 --ply x.ply
    expect_error 2 "needs --slice K" "$BIN/inspect" c.cut v.vpl --ply x.ply
    expect_error 2 "--slice 99999: c.cut holds [0-9]+ slices" "$BIN/inspect" c.cut v.vpl --slice 99999 --ply x.ply
    "$BIN/vplgen" "$SCENE" -o other.vpl --count 3000 --seed 2 -q
    expect_error 1 "c.cut: was made from other VPLs than other.vpl" "$BIN/inspect" c.cut other.vpl --slice 2 --ply x.ply
    [ ! -e x.ply ]
}

# stats IMAGE CROP: per-channel means of a region WxH+X+Y, on one line
stats() { oiiotool "$1" --cut "$2" --printstats 2>/dev/null | awk '/Stats Avg:/ { print $3, $4, $5; exit }'; }

test_png_of_a_slice_matrix_raw_sorted_and_mask() {
    small_pipeline 100000 --keep-mask  # one slice: its visible fraction is the file's
    "$BIN/inspect" vis.vis --json > vis.json
    rows=$(json_get vis.json counts.entries); cols=300; rows=$((rows / cols))
    "$BIN/inspect" vis.vis --slice 0 --png m.png --json > png.json
    read -r w h < <(oiiotool --info m.png | grep -oE '[0-9]+ x +[0-9]+' | tr -d ' ' | tr x ' ')
    # three panels, each over a gap of 2 rows and a band of 8 showing how its columns were completed
    [ "$w" = $((3 * cols + 12)) ] && [ "$h" = $((rows + 10)) ] || { echo "m.png is ${w}x$h for $rows x $cols with a mask"; return 1; }
    # the band's columns of each kind: as the slice's statistics count them (one slice: the file's)
    [ "$(json_get png.json png.columns.traced_fully)" = "$(json_get vis.json metadata.columns_full)" ]
    [ "$(( $(json_get png.json png.columns.matched) + $(json_get png.json png.columns.matched_complement) + $(json_get png.json png.columns.matched_constant) ))" = "$(json_get vis.json metadata.matches)" ]
    [ "$(json_get png.json png.columns.proven)" = "$(json_get vis.json counts.columns_proven)" ]
    [ "$(json_get png.json png.columns.stored)" = 0 ] && [ "$(json_get png.json png.columns.constant)" = 0 ]
    # ... and the band under the raw panel is 8 rows of its colours: red traced fully, blue
    # matched, purple matched to a complement, yellow to the constant column, green proven
    band=$(oiiotool m.png --cut "${cols}x8+0+$((rows + 2))" --colorcount "0.8627451,0.2352941,0.1960784:0.2745098,0.4705882,0.9215686:0.6666667,0.3137255,0.8235294:0.9215686,0.8235294,0.2352941:0.2352941,0.7450980,0.3529412" 2>/dev/null | awk '{ printf "%s ", $1 }')
    want="$(( 8 * $(json_get png.json png.columns.traced_fully) )) $(( 8 * $(json_get png.json png.columns.matched) )) $(( 8 * $(json_get png.json png.columns.matched_complement) )) $(( 8 * $(json_get png.json png.columns.matched_constant) )) $(( 8 * $(json_get png.json png.columns.proven) )) "
    [ "$band" = "$want" ] || { echo "band pixels '$band', columns say '$want'"; return 1; }
    visible=$(json_get vis.json counts.visible_fraction)
    read -r raw _ < <(stats m.png "${cols}x${rows}+0+0")
    read -r sorted _ < <(stats m.png "${cols}x${rows}+$((cols + 6))+0")
    python3 -c "import sys; v, a, b = map(float, sys.argv[1:]); assert abs(a - v) < 1e-3 and abs(b - v) < 1e-3, (v, a, b)" "$visible" "$raw" "$sorted"
    # without the mask: two panels
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o nomask.vis -q
    "$BIN/inspect" nomask.vis --slice 0 --png n.png --json > n.json
    oiiotool --info n.png | grep -q "$((2 * cols + 6)) x"
    # without the mask, proven and constant matches are one kind
    [ "$(json_get n.json png.columns.constant)" = "$(( $(json_get png.json png.columns.proven) + $(json_get png.json png.columns.matched_constant) ))" ]
    [ "$(json_get n.json png.columns.traced_fully)" = "$(json_get png.json png.columns.traced_fully)" ]
    # amc's stored columns completed from their samples are told from those traced fully by the mask
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o amc.vis --method amc --keep-mask -q
    "$BIN/inspect" amc.vis --json > amc.json
    "$BIN/inspect" amc.vis --slice 0 --png a.png --json > a.json
    [ "$(( $(json_get a.json png.columns.stored) + $(json_get a.json png.columns.traced_fully) ))" = "$cols" ]
    [ "$(json_get a.json png.columns.traced_fully)" = "$(json_get amc.json metadata.columns_full)" ]
}

# The bands of every slice's --png, added up: the file's totals of columns traced fully,
# matched (to a stored column, its complement or the constant column: columns_constant) and
# proven.
test_png_column_kinds_add_up_over_the_slices() {
    small_pipeline 200 --keep-mask
    "$BIN/inspect" vis.vis --json > vis.json
    n=$(json_get vis.json counts.slices)
    [ "$n" -gt 3 ] || { echo "only $n slices"; return 1; }
    for k in $(seq 0 $((n - 1))); do "$BIN/inspect" vis.vis --slice "$k" --png "m$k.png" --json > "m$k.json"; done
    python3 - vis.json "$n" <<'PY'
import json, sys
v = json.load(open(sys.argv[1]))
total = {}
for k in range(int(sys.argv[2])):
    for kind, count in json.load(open("m%d.json" % k))["png"]["columns"].items():
        total[kind] = total.get(kind, 0) + count
m, c = v["metadata"], v["counts"]
assert total["traced_fully"] == m["columns_full"], (total, m["columns_full"])
assert total["matched"] + total["matched_complement"] + total["matched_constant"] == m["matches"], (total, m["matches"])
assert total["proven"] == c["columns_proven"] > 0, (total, c["columns_proven"])
assert total["matched_constant"] == c["columns_constant"], (total, c["columns_constant"])
assert total["stored"] == 0 and total["constant"] == 0 and total["matched"] > 0 and total["matched_constant"] > 0, total
assert sum(total.values()) == c["columns"], (total, c["columns"])
PY
}

# inspect --diff A B RECEIVERS --heatmap: each pixel, the fraction of its receivers' entries that
# differ. One receiver a pixel here (1 spp): the pixels with some are the rows with some, and
# none against the file itself, every receiver's pixel then the colour map's 0.
test_diff_heatmap_shows_where_entries_differ() {
    small_pipeline 300
    "$BIN/complete-vis" "$SCENE" r.rcv s.slc c.cut -o full.vis --method full -q
    "$BIN/inspect" --diff full.vis vis.vis r.rcv --heatmap d.png --json > d.json
    oiiotool --info d.png | grep -q "48 x  *36"
    python3 - d.json <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
h = d["heatmap"]
assert d["mismatches"] > 0 and 0 < d["rows_differing"] <= d["mismatches"], d
assert h["pixels_differing"] == d["rows_differing"], (h, d["rows_differing"])
assert 0 < h["scale_max"] <= 1 and (h["width"], h["height"]) == (48, 36), h
PY
    "$BIN/inspect" --diff vis.vis vis.vis r.rcv --heatmap self.png --json > self.json
    [ "$(json_get self.json heatmap.pixels_differing)" = 0 ] && [ "$(json_get self.json rows_differing)" = 0 ]
    read -r zero grey < <(oiiotool self.png --colorcount "0.266667,0.003922,0.329412:0.156863,0.156863,0.156863" 2>/dev/null | awk '{ printf "%s ", $1 } END { print "" }')
    [ $((zero + grey)) = $((48 * 36)) ] && [ "$zero" -gt 1000 ] || { echo "self diff: $zero pixels at 0, $grey background"; return 1; }
    # refused: no receiver file, another kind of file, receivers of another image; no image left
    expect_error 2 "--diff --heatmap takes two visibility files and their receiver file" "$BIN/inspect" --diff full.vis vis.vis --heatmap x.png
    expect_error 1 "s.slc: offset 8: wrong kind: this is a slices file, expected receivers" "$BIN/inspect" --diff full.vis vis.vis s.slc --heatmap x.png
    "$BIN/receivergen" "$SCENE" -o other.rcv --width 20 --height 10 -q
    expect_error 1 "full.vis: was made from other receivers than other.rcv" "$BIN/inspect" --diff full.vis vis.vis other.rcv --heatmap x.png
    [ ! -e x.png ]
}

# inspect --slices: each slice's statistics, adding up to the file's totals; bamc's columns each
# traced fully, matched or proven; the text a line a slice under two header lines.
test_slices_statistics_add_up_to_the_totals() {
    small_pipeline 300
    "$BIN/inspect" vis.vis --json > vis.json
    "$BIN/inspect" vis.vis --slices --json > sl.json
    python3 - vis.json sl.json <<'PY'
import json, sys
v, sl = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))["slices"]
m, c = v["metadata"], v["counts"]
assert len(sl) == c["slices"] > 1 and [s["slice"] for s in sl] == list(range(len(sl)))
for key, total in (("rays_traced", m["rays_traced"]), ("rays_sampled", m["rays_sampled"]), ("rays_verification", m["rays_verification"]),
                   ("rays_full", m["rays_full"]), ("columns_full", m["columns_full"]), ("matches", m["matches"]),
                   ("verification_failures", m["verification_failures"]), ("columns_proven", c["columns_proven"])):
    assert sum(s[key] for s in sl) == total, (key, sum(s[key] for s in sl), total)
for s in sl:
    assert s["rays_traced"] == s["rays_sampled"] + s["rays_verification"] + s["rays_full"], s
    assert s["columns_full"] + s["matches"] + s["columns_proven"] == s["cols"], s
    assert 0.025 <= s["final_alpha"] <= 0.4, s
assert all(abs(a["sample_fraction"] - b) < 1e-12 for a, b in zip(sl, c["slice_sample_fraction"]))
assert sum(s["rows"] * s["cols"] for s in sl) == c["entries"]
PY
    lines=$("$BIN/inspect" vis.vis --slices | wc -l)
    [ "$lines" = $(( $(json_get vis.json counts.slices) + 2 )) ] || { echo "--slices printed $lines lines"; return 1; }
    expect_error 1 "r.rcv: offset 8: wrong kind: this is a receivers file, expected visibility" "$BIN/inspect" r.rcv --slices
    expect_error 2 "--slices takes one visibility file" "$BIN/inspect" vis.vis vis.vis --slices
    # --slice K: that slice's line alone, the same as in the whole list
    "$BIN/inspect" vis.vis --slices --slice 1 --json > one.json
    python3 -c 'import json, sys; a = json.load(open(sys.argv[1]))["slices"]; b = json.load(open(sys.argv[2]))["slices"]; assert a == [b[1]], (a, b[1])' one.json sl.json
    [ "$("$BIN/inspect" vis.vis --slices --slice 1 | wc -l)" = 3 ]
    [ "$("$BIN/inspect" vis.vis --slices --slice 1 | tail -n 1)" = "$("$BIN/inspect" vis.vis --slices | sed -n 4p)" ]
    expect_error 2 "--slice 99999: vis.vis holds [0-9]+ slices" "$BIN/inspect" vis.vis --slices --slice 99999
}

test_heatmap_and_histogram_of_sample_fractions() {
    small_pipeline 300
    "$BIN/inspect" vis.vis --json > vis.json
    python3 - vis.json <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))["counts"]
h = c["sample_fraction_histogram"]
assert sum(h["counts"]) == c["slices"], h
w = h["bin_width"]
for f in c["slice_sample_fraction"]:
    assert h["counts"][min(len(h["counts"]) - 1, int(f // w))] > 0
PY
    "$BIN/inspect" vis.vis | grep -q "histogram of per-slice sample fractions"
    "$BIN/inspect" vis.vis r.rcv --heatmap h.png -q
    oiiotool --info h.png | grep -q "48 x  *36"
    # one slice drawn at its own fraction: every pixel the top of the colour map (253, 231, 37)
    # but the background ones (grey 40); one receiver per pixel here
    "$BIN/slice" r.rcv -o one.slc --size 100000 -q
    "$BIN/cluster" v.vpl r.rcv one.slc -o one.cut --clusters 300 -q
    "$BIN/complete-vis" "$SCENE" r.rcv one.slc one.cut -o one.vis -q
    "$BIN/inspect" one.vis r.rcv --heatmap one.png -q
    "$BIN/inspect" r.rcv --json > r.json
    read -r top grey < <(oiiotool one.png --colorcount "0.992157,0.905882,0.145098:0.156863,0.156863,0.156863" 2>/dev/null |
                          awk 'NF == 2 && $1 ~ /^[0-9]+$/ { printf "%s ", $1 } END { print "" }')
    [ "$top" = $((48 * 36 - $(json_get r.json counts.background))) ] && [ "$grey" = "$(json_get r.json counts.background)" ] ||
        { echo "top $top, grey $grey, background $(json_get r.json counts.background)"; return 1; }
}

test_exports_refuse_bad_requests_and_leave_nothing() {
    small_pipeline 300
    expect_error 2 "--png needs --slice" "$BIN/inspect" vis.vis --png m.png
    expect_error 2 "holds [0-9]+ slices" "$BIN/inspect" vis.vis --slice 99999 --png m.png
    expect_error 2 "needs the receiver file" "$BIN/inspect" vis.vis --heatmap h.png
    expect_error 2 "needs a VPL file or a receiver file" "$BIN/inspect" s.slc --ply p.ply
    "$BIN/receivergen" "$SCENE" -o other.rcv --width 40 --height 30 -q
    expect_error 1 "vis.vis: was made from other receivers than other.rcv" "$BIN/inspect" vis.vis other.rcv --heatmap h.png
    # a visibility file cut short: nothing written
    head -c 20000 vis.vis > cut.vis
    expect_error 1 "cut.vis" "$BIN/inspect" cut.vis r.rcv --slice 0 --png m.png --heatmap h.png
    [ ! -e m.png ] && [ ! -e h.png ] && [ ! -e p.ply ]
}

test_compare_gives_the_analytic_errors() {
    oiiotool --create 8x6 3 --fill:color=0.25,0.25,0.25 8x6 -d float -o a.exr
    oiiotool --create 8x6 3 --fill:color=0.5,0.5,0.5 8x6 -d float -o b.exr
    "$ROOT/pipelines/compare" a.exr b.exr d.exr --json > c.json
    python3 - c.json <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
g = 0.5 ** (1 / 2.2) - 0.25 ** (1 / 2.2)
assert abs(c["rmse"] - g) < 1e-6, c
assert abs(c["relmse"] - 0.0625 / 0.26) < 1e-6, c
assert abs(c["max_error"] - 0.25) < 1e-7 and abs(c["mean_error"] - 0.25) < 1e-7, c
PY
    read -r m _ < <(stats d.exr 8x6+0+0)
    python3 -c "import sys; assert abs(float(sys.argv[1]) - (0.5 ** (1 / 2.2) - 0.25 ** (1 / 2.2))) < 1e-5" "$m"
    "$ROOT/pipelines/compare" a.exr a.exr | grep -q "RMSE (1/2.2) 0.000000"
    oiiotool --create 4x4 3 -d float -o small.exr
    expect_error 1 "small.exr: is 4x4, a.exr is 8x6" "$BIN/inspect" --compare a.exr small.exr --diff-image d2.png
    [ ! -e d2.png ]
    expect_error 1 "missing.exr" "$ROOT/pipelines/compare" a.exr missing.exr
    expect_exit 2 "$ROOT/pipelines/compare" a.exr
}

# inspect IMAGE: an image (no container) is described from its own header: combine's EXR gives
# its lineage (the radiance and receivers it came from, the parameters, the stages' seconds and
# their total), size and channels; its statistics are those of its pixels (a constant image's
# mean, min and max; values not finite counted, and left out of the mean); a crop's window; a file neither image nor container keeps
# the container's error.
test_inspect_describes_an_image_and_its_lineage() {
    small_pipeline 200
    "$BIN/reference" "$SCENE" v.vpl r.rcv -o ref.rad -q
    echo '{"seconds_shade": 1.25, "seconds_cluster": 0.5}' > t.json
    "$BIN/combine" r.rcv ref.rad -o i.exr --png i.png --attributes t.json -q
    "$BIN/inspect" i.exr --json > i.json
    "$BIN/inspect" ref.rad --json > rad.json
    [ "$(json_get i.json kind)" = image ]
    [ "$(json_get i.json width)" = 48 ]
    [ "$(json_get i.json height)" = 36 ]
    [ "$(json_get i.json channels)" = '["R", "G", "B"]' ]
    [ "$(json_get i.json program)" = reference ]
    [ "$(json_get i.json inputs.0.id)" = "$(json_get rad.json id)" ]
    "$BIN/inspect" r.rcv --json > rcv.json
    [ "$(json_get i.json inputs.1.id)" = "$(json_get rcv.json id)" ]
    [ "$(json_get i.json metadata.seconds_total)" = 1.75 ]
    [ "$(json_get i.json counts.pixels)" = 1728 ]
    [ "$(json_get i.json counts.non_finite)" = 0 ]
    "$BIN/inspect" i.exr > i.txt
    grep -q "  format      openexr, 48 x 36, float" i.txt || { cat i.txt; return 1; }
    grep -q "  inputs      radiance:$(json_get rad.json id) receivers:" i.txt
    "$BIN/inspect" i.png --json > p.json
    [ "$(json_get p.json format)" = png ]
    # a constant image, and one NaN
    oiiotool --create 4x2 3 --fill:color=0.25,0.5,2 4x2 -d float -o c.exr
    "$BIN/inspect" c.exr --json > c.json
    [ "$(json_get c.json counts.mean)" = "[0.25, 0.5, 2.0]" ]
    [ "$(json_get c.json counts.max)" = "[0.25, 0.5, 2.0]" ]
    [ "$(json_get c.json counts.min)" = "[0.25, 0.5, 2.0]" ]
    [ "$(json_get c.json program)" = "" ]
    oiiotool --create 4x2 3 --fill:color=nan,0.5,2 4x2 -d float -o nan.exr
    "$BIN/inspect" nan.exr --json > nan.json
    [ "$(json_get nan.json counts.non_finite)" = 8 ]
    [ "$(json_get nan.json counts.mean)" = "[0.0, 0.5, 2.0]" ]
    "$BIN/receivergen" "$SCENE" -o cr.rcv --width 48 --height 36 --spp 1 --crop 4 5 20 10 -q
    "$BIN/reference" "$SCENE" v.vpl cr.rcv -o cr.rad -q
    "$BIN/combine" cr.rcv cr.rad -o cr.exr -q
    "$BIN/inspect" cr.exr > cr.txt
    grep -q "  window      20 x 10 at (4, 5) of 48 x 36" cr.txt || { cat cr.txt; return 1; }
    echo "neither" > n.txt
    expect_error 1 "n.txt: offset 0: not an intermediate file of this project" "$BIN/inspect" n.txt
}
