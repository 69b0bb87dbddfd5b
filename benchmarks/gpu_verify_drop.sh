#!/usr/bin/env bash
# One device call owed since session 7 (no machine could be had then), about 400 s:
#  1. the stress-CSF drop at R/l0 = 10 on cupy at capillary_safety 0.25 (square, circle, ellipse,
#     side by side, DROP_S s at most) while the kernel, neighbour, solver and step tests run on
#     cupy (they prove the device-side CG stop of cc764cf);
#  2. then the 547k jets step of this tree against .perf/base (421821c), same machine, and this
#     tree at rtol 1e-6 (its CG iterations: RESULTS, "the potential drop's scatter band");
#  3. the neighbour stage piece by piece (profile_neighbors.py: cell_split 1 and 2, the cell
#     table by binary searches against bincount).
# Prepare here (git-ignored):
#   rm -rf .perf/base && mkdir -p .perf/base && git archive 421821c | tar x -C .perf/base && echo "base 421821c" > .perf/base/.label
#   echo "new $(git rev-parse --short HEAD)" > .label
# and through the device tool: carry [".whl", ".perf", ".label"], run  bash benchmarks/gpu_verify_drop.sh
# STUDY_CASE="--vary theta=50 --vary velocity=12.75" (carry .carry_study too) runs one d/l0 = 20 case beside step 1
#   (then give KTEST_TIMEOUT=200: the tests share the GPU with it).
# Shorter (a low budget): F32=0 skips the rtol 1e-6 timing, PROFILE=0 the neighbour pieces, DROP_S caps the drops (s), DROP_PERIODS their length (default 3),
#   COMPARE_UNTIL=S skips the timings if step 1 ended after S s.
# Back: $OUT/k (kernel tests), $OUT/drop.tgz (JSONs and logs), $OUT/c (the step times), $OUT/n (neighbours).
export PYTHONUNBUFFERED=1; T0=$(date +%s); O=$OUT; mkdir -p /tmp/drop
S="--set surface_tension_model=csf --set csf_form=stress --set capillary_safety=0.25"
for sh in square circle ellipse; do PYTHONPATH=$PWD timeout ${DROP_S:-200} python3 scripts/validation/droplet.py --backend cupy --resolution 10 --only $sh --periods ${DROP_PERIODS:-3} $S --out /tmp/drop > /tmp/drop/r10_$sh.log 2>&1 & done
if [ -n "${STUDY_CASE:-}" ]; then
  # one study case at d/l0 = 20 beside the tests and drops (its wheels in their own folder, since
  # the stages below reinstall /tmp/site); it must end before the timings, which run alone
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site2 .whl/*.whl
  source benchmarks/study_times.sh; mkdir -p /tmp/study $O/b; cp -rp .carry_study/. /tmp/study/ 2>/dev/null
  ( PYTHONPATH=/tmp/site2:$PWD timeout -s INT ${STUDY_S:-330} python3 -m mpscupy sweep impinging-jets $STUDY_CASE \
      --set preset=paper --set l0=5e-05 $STUDY_TIMES --backend cupy --workers 1 --out /tmp/study > $O/b/sweep.log 2>&1; tar czf $O/b/study.tgz --exclude="*.h5" -C /tmp study ) &
fi
OUT=$O/k KERNELS=1 COMPARE=0 BUDGET=0 KTEST_TIMEOUT=${KTEST_TIMEOUT:-150} bash benchmarks/verify_then_study.sh 2>&1 | tail -12
wait; echo "drops done $(( $(date +%s) - T0 )) s"; for f in /tmp/drop/*.log; do echo "== $f"; grep -E "ratio|pressure|ejected|drift|wall_seconds|steps" $f | head -12; done
tar czf $O/drop.tgz -C /tmp drop
if [ $(( $(date +%s) - T0 )) -gt ${COMPARE_UNTIL:-1000} ]; then echo "no time left for the timings"; else
OUT=$O/c KERNELS=0 COMPARE=1 F32=${F32:-1} F_SET=rtol=1e-6 BUDGET=0 bash benchmarks/verify_then_study.sh 2>&1 | tail -20
fi
[ -n "${STUDY_CASE:-}" ] && tail -12 $O/b/sweep.log
# the neighbour stage piece by piece, both cell sizes, the cell table by binary searches and by
# bincount, in what is left of the call (CALL_S, default 575 s of the 600)
left=$(( ${CALL_S:-575} - ($(date +%s) - T0) )); [ $left -gt 100 ] && left=100; [ $left -lt 40 ] && PROFILE=0
[ "${PROFILE:-1}" = 1 ] && mkdir -p $O/n && PYTHONPATH=/tmp/site:$PWD timeout $left python3 benchmarks/profile_neighbors.py --case impinging-jets:preset=paper,jet_length=0.045 \
  --backend cupy --csv $O/n/neighbors_profile.csv 2>&1 | tee $O/n/profile.log | tail -32
echo "total $(( $(date +%s) - T0 )) s"
