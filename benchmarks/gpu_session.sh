#!/usr/bin/env bash
# One GPU-machine session of froxwarp's CUDA checks and benchmarks, in priority order, each step
# time-boxed (STEPS picks a subset: agree,test,transform,render,frame,suite,video,live,subframing,gstrain). Results come back as
# $OUT/cuda_dump.npz (device agreement), $OUT/results_cuda.tgz (benchmarks/results/*cuda*) and logs.
# Needs Warp staged in /tmp/site (docs/DEVELOPING.md: .device/a, then .device/b + install-warp.sh);
# the NeRF/gsplat step also needs .whl/gsplat-*.whl carried. SUITES picks the suites of the `suite` step;
# FRAME_LIMIT / SUITE_LIMIT (seconds) keep one call under the device's 600 s.
set -u
export PYTHONPATH=$PWD:/tmp/site:${PYTHONPATH:-} PYOPENGL_PLATFORM=egl PYGLET_HEADLESS=true PYTHONUNBUFFERED=1
test -f /tmp/site/.complete || { echo "warp is not staged in /tmp/site on this machine"; exit 3; }
# the checkout is installed editable, as everywhere (its setuptools build needs no network with
# --no-build-isolation); only where that fails is froxwarp.kernels linked into the package by hand
python -c "import froxwarp.kernels" 2>/dev/null \
  || python -m pip install -q --no-deps --no-build-isolation -e . >"$OUT/editable_install.txt" 2>&1 \
  || { echo "editable install failed (see editable_install.txt): linking froxwarp/kernels"; ln -sfn ../kernels froxwarp/kernels; }
if ls .whl/gsplat-*.whl >/dev/null 2>&1; then
  python -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/gsplat-*.whl 2>&1 | tail -3
fi
python -c "import gsplat; print('gsplat', gsplat.__version__)" 2>&1 | tail -1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
STEPS=${STEPS:-agree,test,transform,render,frame,suite}
has() { [[ ",$STEPS," == *",$1,"* ]]; }
step() { local t=$1; shift; echo "== $* (limit ${t}s)"; timeout "$t" "$@"; echo "== rc=$?"; }
has agree && step "${AGREE_LIMIT:-120}" python benchmarks/device_agreement.py --dump "$OUT/cuda_dump.npz" --device cuda:0
has test && step "${TEST_LIMIT:-240}" python -m pytest -q -p no:cacheprovider -k cuda tests/ 2>&1 | tee "$OUT/pytest_cuda.txt"
has transform && step 240 python -m benchmarks.transform_bench --device cuda --repeats 10 \
  --sizes ${SIZES:-4x4x640x400,4x4x1920x1200,8x8x1920x1200}
has render && step 150 python benchmarks/render_bench.py --device cuda:0 --repeats 10
has frame && MAX_JOBS=16 step "${FRAME_LIMIT:-300}" python -m benchmarks.run --device cuda --suite frame
has suite && step "${SUITE_LIMIT:-400}" python -m benchmarks.run --device cuda --suite "${SUITES:-tradeoff,scaling,paper}"
has video && step "${VIDEO_LIMIT:-400}" python -m benchmarks.run --device cuda --suite video
has live && step "${LIVE_LIMIT:-300}" python -m benchmarks.live_bench --device cuda --size "${LIVE_SIZE:-4x4x1920x1200}" \
  --frames "${LIVE_FRAMES:-64}"
has subframing && step "${SUBFRAMING_LIMIT:-200}" python -m benchmarks.run --device cuda --suite subframing
# 3DGS training against froxwarp (issue 26): one scene and start a call (gsplat's JIT build ~100 s on a fresh machine)
has gstrain && MAX_JOBS=16 step "${GSTRAIN_LIMIT:-540}" python -m benchmarks.gs_train --device cuda \
  --scene "${GS_SCENE:-classroom-960x600}" --start "${GS_START:-random}" --seconds "${GS_SECONDS:-300}"
(cd benchmarks/results && tar czf "$OUT/results_cuda.tgz" *cuda* 2>/dev/null)
ls -la "$OUT"
