#!/usr/bin/env bash
# The paper's six cases at d/l0 = 20 with a longer statistical window (issue 7): the 2 ms window of
# session 10 holds 3-11 independent snapshots (RESULTS.md, "How many independent snapshots"), too
# few to decide the trends or the 60 deg angle against the experiment's 5%. Same start (2.4 ms at
# 12.75 m/s) and snapshot spacing, to T_END (default 8.4e-3: a 6 ms window, errors about 1.7 times
# smaller), all cases side by side (WORKERS, default 6: one case does not fill an H100/H200).
# The run folders stay in .study_long/ (git-ignored: kept between calls while the machine stays
# warm), so the same command run again resumes them; each call stops itself after CALL_S s
# (default 560) with SIGINT, which lets every case write its snapshot and stop cleanly.
# Through the device tool: carry [".whl", ".label"], run  bash benchmarks/study_long.sh
# Back: $OUT/s/sweep.log and $OUT/s/study.tgz (sweep.nc when all are done, run.json and spray.nc
# of each case, renders; no particles.h5).
export PYTHONUNBUFFERED=1; T0=$(date +%s); O=$OUT; mkdir -p $O/s .study_long
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site .whl/*.whl
PYTHONPATH=/tmp/site:$PWD timeout -s INT ${CALL_S:-560} python3 -m mpscupy sweep impinging-jets --paper-cases \
  --set preset=paper --set l0=5e-05 --t-end ${T_END:-8.4e-3} --snapshot-every 2e-4 --from 2.4e-3 --scale-time 12.75 \
  --backend cupy --workers ${WORKERS:-6} --out .study_long > $O/s/sweep.log 2>&1
tail -12 $O/s/sweep.log
tar czf $O/s/study.tgz --exclude="*.h5" .study_long
echo "total $(( $(date +%s) - T0 )) s"
