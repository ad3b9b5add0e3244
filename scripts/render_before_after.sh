#!/usr/bin/env bash
# Renders a scan completed by two bundles side by side, as `complete` writes it by default
# (2 cm output, the default `--keep` rule; $OLD_KEEP / $NEW_KEEP name another, e.g. the rule
# the old bundle shipped with), with the input as fused and each bundle's raw network output:
#   input (2 cm) · OLD raw (--raw --keep all) · OLD default · NEW raw · NEW default
# top-down and oblique (`sgnn-infer render`), and a table of what each output holds
# (observed / completed m², from the completion summaries) in OUT.md.
#
#   scripts/render_before_after.sh OLD_BUNDLE NEW_BUNDLE SCAN_DIR OUT.png [FRAMES] [UP]
#   e.g. scripts/render_before_after.sh old/default models/default ../shared/data/7scenes-redkitchen \
#        docs/images/kitchen-before-after.png random:0.5@1 ../shared/data/7scenes-redkitchen/gravity-direction.txt
#
# Binaries: $SGNN_INFER (default: the release build in $CARGO_TARGET_DIR or target/).
set -euo pipefail
old=${1:?usage: render_before_after.sh OLD_BUNDLE NEW_BUNDLE SCAN_DIR OUT.png [FRAMES] [UP]}
new=${2:?usage: render_before_after.sh OLD_BUNDLE NEW_BUNDLE SCAN_DIR OUT.png [FRAMES] [UP]}
scan=${3:?usage: render_before_after.sh OLD_BUNDLE NEW_BUNDLE SCAN_DIR OUT.png [FRAMES] [UP]}
png=${4:?usage: render_before_after.sh OLD_BUNDLE NEW_BUNDLE SCAN_DIR OUT.png [FRAMES] [UP]}
frames=${5:-random:0.5@1}
up=${6:-auto}
infer=${SGNN_INFER:-${CARGO_TARGET_DIR:-target}/release/sgnn-infer}
[ -x "$infer" ] || { echo "render_before_after.sh: no sgnn-infer at $infer (cargo build --release -p sgnn-runtime, or set SGNN_INFER)" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$infer" -q fuse "$scan" -o "$tmp/input.tsdf" --voxel-size 0.02 --frames "$frames" --up "$up"
keep_old=(); [ -n "${OLD_KEEP:-}" ] && keep_old=(--keep "$OLD_KEEP")
keep_new=(); [ -n "${NEW_KEEP:-}" ] && keep_new=(--keep "$NEW_KEEP")
for m in old new; do
  bundle=$old; keep=("${keep_old[@]}")
  [ "$m" = new ] && { bundle=$new; keep=("${keep_new[@]}"); }
  vs=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['voxel_size_m'])" "$bundle/manifest.json")
  "$infer" -q complete "$scan" -m "$bundle" -o "$tmp/$m-raw.glb" --frames "$frames" --up "$up" \
    --raw --keep all --voxel-size "$vs" --save-tsdf "$tmp/$m-raw.tsdf" --summary-json "$tmp/$m-raw.json"
  "$infer" -q complete "$scan" -m "$bundle" -o "$tmp/$m.glb" --frames "$frames" --up "$up" "${keep[@]}" \
    --save-tsdf "$tmp/$m.tsdf" --summary-json "$tmp/$m.json"
done
"$infer" -q render "$tmp/input.tsdf" "$tmp/old-raw.tsdf" "$tmp/old.tsdf" "$tmp/new-raw.tsdf" "$tmp/new.tsdf" -o "$png"
python3 - "$tmp" "$old" "$new" "$scan" "$frames" "${OLD_KEEP:-the default rule}" "${NEW_KEEP:-the default rule}" > "${png%.png}.md" <<'PY'
import json, sys
tmp, old, new, scan, frames, old_keep, new_keep = sys.argv[1:]
def find(d, key):
    """The first value of `key` anywhere in a nested summary."""
    if isinstance(d, dict):
        if key in d:
            return d[key]
        for v in d.values():
            r = find(v, key)
            if r is not None:
                return r
    elif isinstance(d, list):
        for v in d:
            r = find(v, key)
            if r is not None:
                return r
    return None
print(f"# {scan}, frames {frames}: `complete` with two bundles\n")
# The up direction changes every number (1.9° between the gravity file and the estimate moved the
# kitchen's raw completed area by 12 %, docs/evaluation.md), so the table says which it used.
up = json.load(open(f"{tmp}/new-raw.json")).get("up") or {}
up_text = f"up {up.get('source', '?')}: ({', '.join(f'{c:.4f}' for c in up.get('up', []))})"
print(f"old = `{old}` (kept: {old_keep}), new = `{new}` (kept: {new_keep}); raw = `--raw --keep all` at the bundle's voxel size, default = 2 cm blended; {up_text}.\n")
print("| output | observed m² | completed m² | triangles |")
print("|---|---:|---:|---:|")
for name in ["old-raw", "old", "new-raw", "new"]:
    s = json.load(open(f"{tmp}/{name}.json"))
    obs, comp, tri = find(s, "observed_area_m2"), find(s, "completed_area_m2"), find(s, "triangles")
    fmt = lambda v: "–" if v is None else (f"{v:.2f}" if isinstance(v, float) else str(v))
    print(f"| {name} | {fmt(obs)} | {fmt(comp)} | {fmt(tri)} |")
PY
echo "wrote $png and ${png%.png}.md"
