#!/usr/bin/env bash
# One device call, three things side by side on one GPU (each is latency-bound, so they share it):
#   d/  issue 4: the 2D drop with the stress CSF on cupy at R/l0 = 10 and 20 (square, circle,
#       ellipse as separate processes), the numpy rows of benchmarks/RESULTS.md's cupy counterpart;
#   f/  issue 8: the 60 deg / 12.75 m/s study case at d/l0 = 15 with ppe_values=float32, to set its
#       spray metrics beside the float64 case of the study;
#   t/  the tests changed since the last full cupy run.
# Carry [".whl"]. Run: bash benchmarks/gpu_drops_f32.sh   (LIMIT: seconds each part may run)
set -u
O=$OUT; T0=$(date +%s); L=${LIMIT:-240}
OUT=$O/a STAGES=none bash benchmarks/gpu_run.sh > /tmp/a.log 2>&1   # installs the carried wheels
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
mkdir -p $O/d $O/f $O/t
CSF="--set surface_tension_model=csf --set csf_form=stress"
for r in 10 20; do for run in square circle ellipse; do
  timeout $L python3 scripts/validation/droplet.py --backend cupy --dim 2 --resolution $r --only $run $CSF \
    --out $O/d > $O/d/R${r}_$run.log 2>&1 &
done; done
timeout -s INT $L python3 -m mpscupy sweep impinging-jets --vary theta=60 --vary velocity=12.75 \
  --set preset=paper --set l0=6.6667e-05 --set ppe_values=float32 --t-end 4.4e-3 --snapshot-every 2e-4 \
  --from 2.4e-3 --backend cupy --workers 1 --out /tmp/f32 > $O/f/sweep.log 2>&1 &
timeout 150 python3 -m pytest -q --backend cupy --tb=short -p no:cacheprovider tests/test_kernels.py \
  tests/test_sweep.py -k "gpu_cluster or ppe_operator" > $O/t/pytest.log 2>&1
tail -2 $O/t/pytest.log
wait
tar czf $O/f/f32.tgz --exclude="*.h5" -C /tmp f32 2>/dev/null
tail -4 $O/f/sweep.log; for f in $O/d/*.log; do echo "== $f"; tail -4 $f; done
echo "total $(( $(date +%s) - T0 )) s"
