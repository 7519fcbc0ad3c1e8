#!/usr/bin/env bash
# One GPU-machine session of froxwarp's CUDA checks and benchmarks, in priority order, each step
# time-boxed; results and logs go to $OUT (and benchmarks/results/ there). Needs Warp staged in
# /tmp/site (see ../shared/device/README.md: .device/a then .device/b + install-warp.sh).
set -u
export PYTHONPATH=/tmp/site:${PYTHONPATH:-} PYOPENGL_PLATFORM=egl PYGLET_HEADLESS=true PYTHONUNBUFFERED=1
test -f /tmp/site/.complete || { echo "warp is not staged in /tmp/site on this machine"; exit 3; }
pip install --no-deps --no-build-isolation -q -e . >/dev/null 2>&1 || echo "note: editable install failed"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
step() { local t=$1; shift; echo "== $* (limit ${t}s)"; timeout "$t" "$@"; echo "== rc=$?"; }
step ${T_TEST:-150} python -m pytest -q -k cuda tests/test_froxelize.py tests/test_classify.py tests/test_reduce.py \
  tests/test_render.py tests/test_store.py 2>&1 | tee "$OUT/pytest_cuda.txt"
step ${T_TRANSFORM:-150} python -m benchmarks.transform_bench --device cuda --repeats 10 \
  --sizes ${SIZES:-4x4x640x400,4x4x1920x1200,8x8x1920x1200}
cp benchmarks/results/transform_cuda.* "$OUT/" 2>/dev/null
step ${T_RENDER:-150} python benchmarks/render_bench.py --device cuda:0 --repeats 10 --views 0,5 --no-loo
cp benchmarks/results/render_cuda_* "$OUT/" 2>/dev/null
ls -la "$OUT"
