#!/usr/bin/env bash
# rtol 1e-6 against 1e-8 on the spray metrics at d/l0 = 15 on the GPU (issue 8's rtol candidate:
# session 8 checked d/l0 = 6 on the CPU), 60 deg / 12.75 m/s, the study's times, the two side by
# side on one card; then, if RTOL_UNTIL s have not passed, the step timing of gpu_step_timing.sh
# without numpy. Carry [".whl", ".perf", ".label"]. Back: $OUT/r (the sweep: table, sweep.nc,
# run.json, spray.nc), $OUT/t and $OUT/c.
export PYTHONUNBUFFERED=1; T0=$(date +%s); O=$OUT; mkdir -p $O/r /tmp/rt
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site .whl/*.whl
source benchmarks/study_times.sh
PYTHONPATH=/tmp/site:$PWD timeout -s INT ${SWEEP_S:-240} python3 -m mpscupy sweep impinging-jets --vary rtol=1e-8,1e-6 \
  --set preset=paper --set l0=6.6667e-05 --set theta=60 --set velocity=12.75 $STUDY_TIMES \
  --backend cupy --workers 2 --out /tmp/rt > $O/r/sweep.log 2>&1
tail -5 $O/r/sweep.log; tar czf $O/r/rt.tgz --exclude="*.h5" -C /tmp rt
echo "sweep done $(( $(date +%s) - T0 )) s"
if [ $(( $(date +%s) - T0 )) -lt ${RTOL_UNTIL:-250} ]; then NUMPY=0 bash benchmarks/gpu_step_timing.sh; fi
echo "total $(( $(date +%s) - T0 )) s"
