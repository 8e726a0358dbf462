#!/usr/bin/env bash
# The whole measurement round (issues 15 and 23), by hand (~20 minutes on the project's 2-core
# machine): every harness case against its floor (faces read and checked), the direct
# fingerprint A/B, frames, texture against the EXR alone, the parallel executors (speed-up plot),
# incremental edits, tiles and the scaling sweep. (The growth sweep, 10³–10⁶ items, takes
# ~25 minutes and 7 GiB: run benchmarks/bench_growth.py on its own.) Output: benchmarks/_work/round.log (the printed
# tables) and round.jsonl (the harness's figures, one JSON line a case).
# usage: bash benchmarks/round.sh   (with usdprobe and its [bench,dask] extras installed)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
work=$here/_work
mkdir -p "$work"
log=$work/round.log
json=$work/round.jsonl
rm -f "$json"
cd "$work"  # never a checkout's root: python -m puts the working directory on sys.path
step() { echo "=== $(date +%H:%M:%S) load $(cut -d' ' -f1-3 /proc/loadavg): $*" | tee -a "$log"; }
: > "$log"
harness() { step "harness $*"; python "$here/harness.py" "$@" --json "$json" 2>&1 | tee -a "$log"; }
harness --meshes 1000 --points 10000 --repeat 5
harness --meshes 1000 --points 10000 --repeat 5 --no-fingerprints
harness --meshes 1000 --points 10000 --repeat 5 --floor-faces
harness --meshes 10000 --points 1000 --repeat 5
harness --meshes 10000 --points 1000 --repeat 5 --no-fingerprints
harness --meshes 10000 --points 1000 --repeat 3 --floor-faces
harness --meshes 100000 --points 100 --repeat 3 --floor-faces
harness --meshes 10 --points 1000000 --repeat 5
harness --probes 300 --layout grid --repeat 5
harness --probes 300 --layout grid-distinct --repeat 5
for rule in urp urp-forward-plus; do
    harness --meshes 1000 --points 100 --probes 8 --rule $rule --repeat 5
    harness --meshes 1000 --points 100 --probes 4096 --rule $rule --repeat 5
done
step "fingerprints"; python "$here/bench_fingerprints.py" 2>&1 | tee -a "$log"
step "frames"; python "$here/bench_frames.py" 2>&1 | tee -a "$log"
step "texture"; python "$here/bench_texture.py" --against-exr --repeat 5 2>&1 | tee -a "$log"
step "parallel"; python "$here/bench_parallel.py" 2>&1 | grep -v -i -E "warn|hosting" | tee -a "$log"
step "incremental"; python "$here/bench_incremental.py" --repeat 3 2>&1 | tee -a "$log"
step "tiles"; python "$here/bench_tiles.py" --repeat 3 2>&1 | grep -v -i -E "warn|hosting" | tee -a "$log"
step "scaling"; (cd "$here" && python scaling.py --points 100 --repeat 3) 2>&1 | tee -a "$log"
step "done"
