#!/usr/bin/env bash
# Session 11's first device call (~570 s): the near rows' step timing and their cupy tests
# (gpu_step_timing.sh without numpy: this tree against .perf/base, near_rows=false, rtol 1e-6; then
# test_backends / test_neighbors / test_kernels on cupy), then the long study (study_long.sh, with
# its rtol 1e-6 case) for the rest of the call. Should a cupy test fail, the study runs with
# near_rows=false, the whole-row kernels that passed the cupy suite in session 10.
# STUDY=0 runs the whole cupy suite after the timing instead (when the budget is too small for
# the study to get past its start). Later calls on the warm machine: CALL_S=560 bash benchmarks/study_long.sh (FINAL=1 on the last).
# RESERVE: seconds kept after the study for its analysis (FINAL=1) and the tar.
# Carry [".whl", ".perf", ".label"] (.perf/base: fc3fc75, timed on both cards in session 10).
T0=$(date +%s)
NUMPY=0 TEST_S=${TEST_S:-90} bash benchmarks/gpu_step_timing.sh
if grep -qE "[0-9]+ (failed|error)" $OUT/t/pytest.log || ! grep -qE "[0-9]+ passed" $OUT/t/pytest.log; then
  export STUDY_SET="--set near_rows=false"; echo "cupy tests not clean: study with near_rows=false"; fi
if [ "${STUDY:-1}" = 0 ]; then
  # too little device time for the study to pass its 2.4 ms start: the whole cupy suite instead
  left=$(( ${UNTIL:-570} - ($(date +%s) - T0) - 10 ))
  if [ $left -gt 60 ]; then mkdir -p $OUT/full; PYTHONPATH=/tmp/site:$PWD timeout $left python3 -m pytest tests -q \
    --backend cupy -p no:cacheprovider --tb=line > $OUT/full/pytest.log 2>&1; tail -4 $OUT/full/pytest.log; fi
  echo "call total $(( $(date +%s) - T0 )) s"; exit 0
fi
FOCUS=${FOCUS:-1} CALL_S=$(( ${UNTIL:-570} - ($(date +%s) - T0) - ${RESERVE:-25} )) bash benchmarks/study_long.sh
echo "call total $(( $(date +%s) - T0 )) s"
