#!/usr/bin/env bash
# The GPU checks and benchmarks of mpscupy in one command, on any machine with a CUDA GPU:
#
#   bash benchmarks/gpu_suite.sh OUTDIR
#
# Stages (each timed; "name status seconds" lines in OUTDIR/stages.txt):
#   env         nvidia-smi, Python and package versions            -> OUTDIR/env.txt
#   tests       python -m pytest -q --backend cupy                 -> OUTDIR/pytest_cupy.log
#   cuda_source the fused kernels' CUDA source compiles (NVRTC/nvcc) -> OUTDIR/cuda_source.log
#   steps       ms per step by stage, cupy x pcg-jacobi/cg, the jets at the paper's resolution
#               (547,552 particles) and a smaller column (182,448)  -> OUTDIR/step_time.csv, backends.csv
#   surface     the 547k jets, cupy x pcg-jacobi: scheme=paper (Kondo's potential), the capillary
#               stress alone (scheme=capillary fragment_cohesion=0), scheme=capillary
#                                                                  -> OUTDIR/surface/step_time.csv
#   reorder     the 547k jets (scheme=paper), cupy x pcg-jacobi: particles sorted by cell in
#               memory or not (reorder_every=0), with stored PPE values or ppe_values=free
#                                                                  -> OUTDIR/reorder/step_time.csv
#   solve       the 547k jets (scheme=paper), cupy: pcg-mixed (inner rtol 1e-6, the default, 1e-3, 1e-5; with
#               ppe_values=free) against pcg-jacobi with float64 and float32 values
#                                                                  -> OUTDIR/solve/step_time.csv
#   backends    the backends x solvers grid (2D/3D dam breaks, jets) -> the same CSVs, backends.png
#   neighbors   neighbour search against N, cupy                   -> OUTDIR/neighbors.csv
#   profile     the neighbour stage piece by piece on the 547k jets -> OUTDIR/neighbors_profile.csv
#   memory      GPU memory of the search at 2,000,000 particles    -> OUTDIR/memory_neighbors.json
#   stability   the stiff and extreme cases on cupy                -> OUTDIR/stability.json
#   spray       the jets at d/l0 = 20, 60 deg / 12.75 m/s, to 3.2 ms with each surface-tension
#               treatment (scheme=capillary, scheme=paper, capillary with fragment_cohesion=0;
#               SPRAY_RUNS: other runs, one line of KEY=VALUE ... each),
#               analysed over 1.6-3.2 ms: breakup length, angles, SMD, the share of particles
#               flying alone (about 2 min a run on an H100)     -> OUTDIR/spray/spray.csv, runs
#               SPRAY_LONG=1: each run resumed to 4.4 ms with snapshots every 0.2 ms and analysed
#               again over 2.4-4.4 ms as well (the short window's spray.nc kept as
#               spray_1.6ms.nc; both windows in spray.csv)
#   drops       the drop validation on cupy (scripts/validation/droplet.py): 2D at R/l0 = 10, 20
#               (circle, ellipse, square, 3 periods) and 40 (2 periods), 3D at R/l0 = 10 (the
#               three) and 13 (circle, ellipse), all side by side; DROP_SET: KEY=VALUE ... for
#               every run                                         -> OUTDIR/drops/*.json, *.log
#   extra_N     each line of $EXTRA, run by bash in the repository root (for validation runs):
#                 EXTRA="python scripts/validation/dam_break.py --backend cupy" bash benchmarks/gpu_suite.sh out
#
# Every stage's output is also in OUTDIR/<stage>.log. A failing stage does not stop the others;
# the suite exits 1 if any stage failed. A stage that cannot run here (no GPU, no CUDA compiler)
# says so and counts as skipped, not failed; but a machine that has nvidia-smi and cannot
# import cupy fails the env stage. Environment: STAGES (space-separated subset, default all),
# PYTHON (default python), EXTRA (newline-separated commands), PYTEST_ARGS (appended to pytest).
set -uo pipefail

if [ $# -ne 1 ]; then
    echo "usage: bash benchmarks/gpu_suite.sh OUTDIR" >&2
    exit 2
fi
mkdir -p "$1" || exit 2
OUT="$(cd "$1" && pwd)"
cd "$(dirname "$0")/.." || exit 2
ROOT="$PWD"
PY="${PYTHON:-python}"
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"
STAGES="${STAGES:-env tests cuda_source steps surface reorder solve backends neighbors profile memory stability spray drops}"
: > "$OUT/stages.txt"
FAILED=0
HAVE_CUPY=0
if "$PY" -c "import cupy; assert cupy.cuda.runtime.getDeviceCount() > 0" > /dev/null 2>&1; then
    HAVE_CUPY=1
fi

# run_stage NAME COMMAND...: run, log to OUT/NAME.log, record status and wall seconds
run_stage() {
    local name="$1"
    shift
    local t0 t1 rc status
    t0=$(date +%s)
    echo "== $name: $*" | tee "$OUT/$name.log"
    "$@" 2>&1 | tee -a "$OUT/$name.log"
    rc=$?
    t1=$(date +%s)
    case "$rc" in
        0) status=ok ;;
        3) status=skipped ;;
        *) status="failed(rc=$rc)"; FAILED=1 ;;
    esac
    echo "$name $status $((t1 - t0))" | tee -a "$OUT/stages.txt"
}

# needs_cupy: exit 3 (skipped) with a message where cupy cannot be used
needs_cupy() {
    if [ "$HAVE_CUPY" != 1 ]; then
        echo "skipped: no usable cupy / CUDA GPU on this machine"
        return 3
    fi
    "$@"
}

stage_env() {
    {
        date -u +"%Y-%m-%dT%H:%M:%SZ"
        uname -a
        git -C "$ROOT" rev-parse HEAD 2> /dev/null || echo "(not a git checkout)"
        if command -v nvidia-smi > /dev/null; then
            nvidia-smi
            nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
        else
            echo "nvidia-smi: not found"
        fi
        "$PY" - << 'EOF'
import platform
import mpscupy
print("python", platform.python_version())
print("mpscupy", mpscupy.__version__)
for mod in ("numpy", "scipy", "pyamg", "h5py", "xarray", "cupy"):
    try:
        m = __import__(mod)
        print(mod, m.__version__)
    except Exception as exc:
        print(mod, "not available:", type(exc).__name__, exc)
try:
    import cupy
    print("CUDA runtime", cupy.cuda.runtime.runtimeGetVersion(), "devices", cupy.cuda.runtime.getDeviceCount())
    print("device 0", cupy.cuda.runtime.getDeviceProperties(0)["name"].decode())
except Exception as exc:
    print("cupy device: not available:", type(exc).__name__, exc)
EOF
    } > "$OUT/env.txt" 2>&1
    cat "$OUT/env.txt"
    if command -v nvidia-smi > /dev/null && [ "$HAVE_CUPY" != 1 ]; then
        echo "a GPU is present (nvidia-smi) but cupy cannot use it: pip install '.[gpu]'"
        return 1
    fi
}

stage_tests() {
    # the log is the one pytest writes; status is pytest's (skips are not failures)
    # shellcheck disable=SC2086
    "$PY" -m pytest -q --backend cupy ${PYTEST_ARGS:-} 2>&1 | tee "$OUT/pytest_cupy.log"
}

stage_cuda_source() {
    "$PY" benchmarks/check_cuda_source.py
    local rc=$?
    [ "$rc" = 2 ] && { echo "skipped: no CUDA compiler found"; return 3; }
    return "$rc"
}

stage_steps() {
    needs_cupy "$PY" benchmarks/bench_backends.py --grid jets --backends cupy --solvers pcg-jacobi,cg \
        --steps 8 --warmup 15 --results "$OUT" --no-plot
}

# jets_variants DIR SOLVER:OPTIONS...: the 547k jets (scheme=paper) with each variant's solver and
# extra case options, one process per variant (each starts from a fresh memory pool and compiles
# its own kernels), labelled by the variant
jets_variants() {
    local dir="$1" jets="impinging-jets:preset=paper,jet_length=0.045,scheme=paper" rc=0 run solver v
    shift
    mkdir -p "$dir"
    for run in "$@"; do
        solver="${run%%:*}"
        v="${run#*:}"
        needs_cupy "$PY" benchmarks/bench_backends.py --case "$jets${v:+,$v}" --backends cupy \
            --solvers "$solver" --steps 8 --warmup 15 --results "$dir" --no-plot \
            --label "$solver${v:+ $v}" || rc=$?
    done
    return "$rc"
}

stage_surface() {
    # the surface-tension treatments' cost at 547k: the paper's potential, the capillary stress
    # alone, the capillary scheme (the stress with the cohesion of fragments)
    jets_variants "$OUT/surface" "pcg-jacobi:" "pcg-jacobi:scheme=capillary,fragment_cohesion=0" \
        "pcg-jacobi:scheme=capillary"
}

stage_reorder() {
    # sorted by cell (the default, every 10 steps) or not, with stored or matrix-free PPE values
    jets_variants "$OUT/reorder" "pcg-jacobi:reorder_every=0" "pcg-jacobi:" "pcg-jacobi:ppe_values=free" \
        "pcg-jacobi:reorder_every=0,ppe_values=free"
}

stage_solve() {
    # the mixed-precision solve against the float64 one and float32 values alone
    jets_variants "$OUT/solve" "pcg-jacobi:" "pcg-jacobi:ppe_values=float32" "pcg-mixed:" \
        "pcg-mixed:mixed_inner_rtol=1e-3" "pcg-mixed:mixed_inner_rtol=1e-5" "pcg-mixed:ppe_values=free"
}

stage_backends() {
    needs_cupy "$PY" benchmarks/bench_backends.py --grid gpu --backends cupy,numpy \
        --solvers pcg-jacobi,cg,amg --numpy-max 20000 --results "$OUT"
}

stage_neighbors() {
    needs_cupy "$PY" benchmarks/bench_neighbors.py --backends cupy --out "$OUT/neighbors.csv"
}

stage_profile() {
    needs_cupy "$PY" benchmarks/profiling.py neighbors --case impinging-jets:preset=paper,jet_length=0.045 \
        --backend cupy --csv "$OUT/neighbors_profile.csv"
}

stage_memory() {
    needs_cupy "$PY" benchmarks/memory_neighbors.py --backend cupy --json "$OUT/memory_neighbors.json"
}

stage_stability() {
    needs_cupy "$PY" benchmarks/stability.py --backend cupy --json "$OUT/stability.json"
}

stage_spray() {
    local rc=0 v label sets kv
    needs_cupy true || return 3
    mkdir -p "$OUT/spray"
    local variants=()
    # one run per line of SPRAY_RUNS (default: the capillary scheme, the paper's, the capillary
    # stress without the cohesion of fragments)
    mapfile -t variants <<< "${SPRAY_RUNS:-scheme=capillary
scheme=paper
scheme=capillary fragment_cohesion=0}"
    for v in "${variants[@]}"; do
        [ -n "$v" ] || continue
        label="${v// /_}"
        label="${label//=/-}"
        sets=""
        for kv in $v; do sets="$sets --set $kv"; done
        # shellcheck disable=SC2086
        "$PY" -m mpscupy run impinging-jets --backend cupy --set preset=paper $sets \
            --t-end 3.2e-3 --snapshot-every 4e-4 --out "$OUT/spray/$label" --overwrite --progress-every 60 &&
            "$PY" -m mpscupy analyze "$OUT/spray/$label" --from 1.6e-3 || { rc=$?; continue; }
        if [ "${SPRAY_LONG:-0}" = 1 ]; then
            # the sheet's length scatters by 2-3 mm between snapshots over 1.6-3.2 ms: a longer,
            # later window (the analysis writes spray.nc again, so keep the first one)
            cp "$OUT/spray/$label/spray.nc" "$OUT/spray/$label/spray_1.6ms.nc" &&
                "$PY" -m mpscupy resume "$OUT/spray/$label" --t-end 4.4e-3 --snapshot-every 2e-4 \
                    --progress-every 60 &&
                "$PY" -m mpscupy analyze "$OUT/spray/$label" --from 2.4e-3 || rc=$?
        fi
    done
    "$PY" - "$OUT/spray" << 'PY'
import sys
from pathlib import Path

import xarray as xr

out = Path(sys.argv[1])
keys = ("breakup_length", "spray_angle", "spray_angle_edges", "spray_angle_flux", "lone_fraction")
with open(out / "spray.csv", "w") as fh:
    fh.write("run,window_from_ms," + ",".join(f"{k}_mean,{k}_sem_eff" for k in keys) + ",smd_10mm,smd_20mm\n")
    for f in sorted([*out.glob("*/spray.nc"), *out.glob("*/spray_1.6ms.nc")]):
        ds = xr.open_dataset(f)
        vals = [f"{float(ds[k + s]):.6g}" for k in keys for s in ("_mean", "_sem_eff")]
        smd = [f"{float(v):.6g}" for v in ds["smd_mean"].values]
        start = f"{float(ds['time'].values[0]) * 1e3:.3g}"
        fh.write(",".join([f.parent.name, start, *vals, *smd]) + "\n")
print((out / "spray.csv").read_text())
PY
    return "$rc"
}

stage_drops() {
    local rc=0 sets="" kv pids=() spec dim res only periods name
    needs_cupy true || return 3
    mkdir -p "$OUT/drops"
    for kv in ${DROP_SET:-}; do sets="$sets --set $kv"; done
    # dim resolution runs periods: one process each, side by side (each is latency-bound)
    for spec in "2 10 circle,ellipse,square 3" "2 20 circle,ellipse,square 3" "2 40 circle 2" \
        "2 40 ellipse 2" "2 40 square 2" "3 10 circle,ellipse,square 3" "3 13 circle 3" "3 13 ellipse 3"; do
        read -r dim res only periods <<< "$spec"
        name="d${dim}_R${res}_${only//,/-}"
        # shellcheck disable=SC2086
        "$PY" scripts/validation/droplet.py --backend cupy --dim "$dim" --resolution "$res" --only "$only" \
            --periods "$periods" $sets --out "$OUT/drops" > "$OUT/drops/$name.log" 2>&1 &
        pids+=($!)
    done
    for p in "${pids[@]}"; do wait "$p" || rc=$?; done
    return "$rc"
}

for s in $STAGES; do
    if declare -F "stage_$s" > /dev/null; then
        run_stage "$s" "stage_$s"
    else
        echo "unknown stage '$s'" | tee -a "$OUT/stages.txt"
        FAILED=1
    fi
done

n=0
while IFS= read -r cmd; do
    [ -z "${cmd// /}" ] && continue
    n=$((n + 1))
    run_stage "extra_$n" bash -c "$cmd"
done <<< "${EXTRA:-}"

echo "stages (name status seconds):"
cat "$OUT/stages.txt"
exit "$FAILED"
