#!/usr/bin/env bash
# The device work owed after session 10, in one call (~430 s): the near rows' step timing
# (gpu_step_timing.sh: this tree against .perf/base, near_rows=false, rtol 1e-6, the cupy tests),
# then the rtol 1e-6 check on the d/l0 = 15 spray (gpu_rtol_check.sh). Then study_long.sh, run
# again and again on the warm machine until its six cases are done.
# Carry [".whl", ".perf", ".label"] (.perf/base: fc3fc75, the tree timed on both cards in session 10).
T0=$(date +%s)
NUMPY=0 TEST_S=${TEST_S:-60} bash benchmarks/gpu_step_timing.sh
RTOL_UNTIL=0 SWEEP_S=${SWEEP_S:-260} bash benchmarks/gpu_rtol_check.sh
echo "owed: total $(( $(date +%s) - T0 )) s"
