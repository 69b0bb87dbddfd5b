#!/usr/bin/env bash
# One device call that first proves this tree's kernels, then times them against a known-good
# tree, then runs study cases with whatever time is left (the kernels -> compare -> study order
# that session 4 planned). Prepare the known-good tree here and carry it (6f27546: the kernels
# that passed the whole cupy suite on an H100 in session 5, 34.23 ms at 547k jets; 421821c: session 6's,
# 30.97 ms on an H100):
#   rm -rf .perf/base && mkdir -p .perf/base && git archive 421821c | tar x -C .perf/base && echo "base 421821c" > .perf/base/.label
#   echo "new $(git rev-parse --short HEAD)" > .label
# then, through the device tool, carry [".whl", ".perf", ".label"] and run
#   BUDGET=480 bash benchmarks/verify_then_study.sh
# BUDGET: seconds from the start until the study must stop (0: no study). The study runs the
# cases given by STUDY_VARY (default theta 60 and 90 at 12.75 m/s; STUDY_VARY=--paper-cases with
# STUDY_WORKERS=3 for all six) at d/l0 = 15 (STUDY_L0=5e-05: d/l0 = 20) on STUDY_WORKERS workers
# sharing the GPU (default 2);
# cases completed in an earlier call and carried back as .carry_study/ are skipped;
# a failing kernel test makes it run from .perf/base instead. Everything comes back under $OUT
# COMPARE=0 skips the two timing stages (F32=0 only the second: this tree with F_SET, default ppe_values=float32); TESTS_UNTIL=S runs the whole cupy suite after the study
# until S seconds from the start. (a/ kernels, c/ compare, f/ the float32-values step, b/ the sweep log and study.tgz without particles.h5).
set -u
T0=$(date +%s); O=$OUT
source benchmarks/study_times.sh
if [ "${KERNELS:-1}" = 1 ]; then
  OUT=$O/a STAGES=kernels KTEST_TIMEOUT=${KTEST_TIMEOUT:-100} bash benchmarks/gpu_run.sh > /tmp/a.log 2>&1
  grep -v "^-r\|^total\|^d" /tmp/a.log | tail -8; cp /tmp/gpu-work/pytest_kernels.log /tmp/k.log
else
  : > /tmp/k.log  # KERNELS=0: this tree's kernels passed in an earlier call
  OUT=$O/a STAGES=none bash benchmarks/gpu_run.sh > /tmp/a.log 2>&1  # still installs the carried wheels
fi
if [ "${COMPARE:-1}" = 1 ]; then
OUT=$O/c STAGES=compare COMPARE_DIR=$PWD/.perf/base CMP_TESTS=0 CMP_TIMEOUT=${CMP_TIMEOUT:-50} \
  CMP_ARGS='--case impinging-jets:preset=paper,jet_length=0.045 --backends cupy --solvers pcg-jacobi --steps 8 --warmup 15' \
  bash benchmarks/gpu_run.sh > /tmp/c.log 2>&1
grep -v "^-r\|^total\|^d" /tmp/c.log | tail -14
# this tree only: the same case with F_SET (default the float32 PPE values; the matrix-free product was timed
# in session 6: twice as slow, so it is no longer run here)
J=impinging-jets:preset=paper,jet_length=0.045
[ "${F32:-1}" = 1 ] && OUT=$O/f STAGES=steps STEP_TIMEOUT=${F32_TIMEOUT:-90} STEP_ARGS="--case $J,${F_SET:-ppe_values=float32} \
  --backends cupy --solvers pcg-jacobi --steps 8 --warmup 15 --label opt-$(cat .label 2>/dev/null | tr ' ' -)" \
  bash benchmarks/gpu_run.sh > /tmp/f.log 2>&1
grep -v "^-r\|^total\|^d" /tmp/f.log | tail -6
fi
TREE=$PWD
if grep -qiE "failed|error" /tmp/k.log; then TREE=$PWD/.perf/base; echo "study from base"; fi
left=$(( ${BUDGET:-300} - ($(date +%s) - T0) )); echo "left for the study: $left s"
if [ $left -gt 100 ]; then
  mkdir -p $O/b /tmp/study
  if [ -d .carry_study ]; then cp -rp .carry_study/. /tmp/study/; fi
  ( cd $TREE && PYTHONPATH=/tmp/site:$TREE timeout -s INT $left python3 -m mpscupy sweep impinging-jets \
      ${STUDY_VARY:---vary theta=60,90 --vary velocity=12.75} --set preset=paper --set l0=${STUDY_L0:-6.6667e-05} $STUDY_TIMES \
      --backend cupy --workers ${STUDY_WORKERS:-2} --out /tmp/study ) > $O/b/sweep.log 2>&1
  tail -12 $O/b/sweep.log
  for d in /tmp/study/theta-*; do [ $(( $(date +%s) - T0 )) -lt ${RENDER_UNTIL:-540} ] && [ -f $d/particles.h5 ] && PYTHONPATH=/tmp/site:$PWD timeout 40 python3 -m mpscupy render $d 2>&1 | tail -1; done
  tar czf $O/b/study.tgz --exclude="*.h5" -C /tmp study
fi
# the whole cupy test suite with what is left before TESTS_UNTIL (0: none)
left=$(( ${TESTS_UNTIL:-0} - ($(date +%s) - T0) ))
if [ $left -gt 60 ]; then
  OUT=$O/t STAGES=tests TEST_TIMEOUT=$left bash benchmarks/gpu_run.sh > /tmp/t.log 2>&1
  grep -v "^-r\|^total\|^d" /tmp/t.log | tail -5
fi
echo "total $(( $(date +%s) - T0 )) s"
