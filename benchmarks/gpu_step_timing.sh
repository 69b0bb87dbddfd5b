#!/usr/bin/env bash
# The 547k jet step on one card, about 250 s: this tree against .perf/base (the tree its .label names) in one call,
# this tree at rtol 1e-6, the backend, neighbour and kernel tests on cupy (cell_split 1, ufunc.at), and
# one numpy step on the same machine's CPU (issue 8's "50 times" ratio).
# Prepare here (git-ignored): .perf/base and .label as in gpu_verify_drop.sh; through the device
# tool: carry [".whl", ".perf", ".label"], run  bash benchmarks/gpu_step_timing.sh
# Back: $OUT/c (the step times), $OUT/w (near_rows=false), $OUT/t (tests), $OUT/np (numpy).
# NUMPY=0 skips the numpy step, NEAR=0 the near_rows=false timing.
export PYTHONUNBUFFERED=1; T0=$(date +%s); O=$OUT
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
OUT=$O/c KERNELS=0 COMPARE=1 F32=1 F_SET=rtol=1e-6 BUDGET=0 bash benchmarks/verify_then_study.sh 2>&1 | grep -E "ms/step|stages"
# this tree with each row's whole list in the short-radius kernels (near_rows=false): the
# near rows' share of the difference, in the same call
J=impinging-jets:preset=paper,jet_length=0.045
[ "${NEAR:-1}" = 1 ] && OUT=$O/w STAGES=steps STEP_TIMEOUT=90 STEP_ARGS="--case $J,near_rows=false --backends cupy \
  --solvers pcg-jacobi --steps 8 --warmup 15 --label whole-rows-$(cat .label 2>/dev/null | tr ' ' -)" \
  bash benchmarks/gpu_run.sh 2>&1 | grep -E "ms/step|stages"
mkdir -p $O/t; PYTHONPATH=/tmp/site:$PWD timeout ${TEST_S:-60} python3 -m pytest tests/test_backends.py tests/test_neighbors.py tests/test_kernels.py \
  -q --backend cupy -p no:cacheprovider > $O/t/pytest.log 2>&1; tail -2 $O/t/pytest.log
if [ "${NUMPY:-1}" = 1 ]; then mkdir -p $O/np
  PYTHONPATH=/tmp/site:$PWD timeout ${NUMPY_S:-150} python3 benchmarks/bench_backends.py --case impinging-jets:preset=paper,jet_length=0.045 \
    --backends numpy --solvers pcg-jacobi --steps 1 --warmup 1 --numpy-steps 1 --numpy-max 700000 \
    --results $O/np/step_time.csv --results-md $O/np/RESULTS_part.md > $O/np/log.txt 2>&1; tail -3 $O/np/log.txt
  lscpu | grep -E "Model name|^CPU\(s\)"; fi
echo "total $(( $(date +%s) - T0 )) s"
