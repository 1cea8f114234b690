#!/usr/bin/env bash
# The GPU check of docs/performance.md ("GPU check"): one script, under 5 minutes on one GPU.
#
#   tools/gpu_check.sh WHEELS_DIR [OUT_DIR]                 on a CUDA machine (default OUT_DIR: out/gpu_check)
#   tools/gpu_check.sh --cpu-dry-run [WHEELS_DIR] [OUT_DIR]  the same sequence on the CPU at tiny sizes
#   GPU_CHECK_CPU_DRY_RUN=1 tools/gpu_check.sh ...           the same as --cpu-dry-run
#
# (a) installs taichi, meshio and dill from WHEELS_DIR (pip --no-index --no-deps --target, the
#     other dependencies, NumPy and h5py included, being the machine's own), skipped when they
#     import already; (b) prints the GPU (nvidia-smi) and the arch Taichi obtained; (c) runs the
#     elastic-shell benchmark at ~0.3, 2.5 and 20 million particles (hybrid and classic, f32);
#     (d) the impact case at the cube's coarse (0.5 mm) and fine (0.36 mm) levels; (e) prints
#     particle-steps/s and device bytes per particle of every run; (f) the agreement of the GPU
#     with a CPU run of the cube at 1 mm (tools/gpu_agreement.py). JSON of every step in OUT_DIR.
# Exits non-zero with a message when there is no GPU/CUDA (unless dry run) or a step failed.
set -u -o pipefail
cd "$(dirname "$0")/.." || exit 2

DRY=${GPU_CHECK_CPU_DRY_RUN:-0}
POSITIONAL=()
for arg in "$@"; do
    case "$arg" in
        --cpu-dry-run) DRY=1 ;;
        -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
        *) POSITIONAL+=("$arg") ;;
    esac
done
WHEELS=${POSITIONAL[0]:-}
OUT_DIR=${POSITIONAL[1]:-out/gpu_check}
PY=${PYTHON:-python3}
BUDGET_S=${GPU_CHECK_BUDGET_S:-290}     # the whole script; each step gets at most what is left
export PYTHONUNBUFFERED=1
mkdir -p "$OUT_DIR" || exit 2
FAILED=()

say() { printf '\n=== %s\n' "$*"; }
die() { printf 'gpu_check: FAILED: %s\n' "$*" >&2; exit 1; }
# run_step NAME LIMIT_S COMMAND...: the command under a timeout of min(LIMIT_S, time left)
run_step() {
    local name=$1 limit=$2; shift 2
    local left=$((BUDGET_S - SECONDS))
    if [ "$left" -lt 10 ]; then
        echo "gpu_check: $name skipped: the ${BUDGET_S} s budget is spent"; FAILED+=("$name (no time left)"); return
    fi
    [ "$limit" -gt "$left" ] && limit=$left
    echo "\$ $*   (limit ${limit} s)"
    local start=$SECONDS
    timeout --kill-after=10 "$limit" "$@" 2>&1 | grep -v '^\[Taichi\] version'
    local rc=${PIPESTATUS[0]}
    echo "($name: exit $rc, $((SECONDS - start)) s)"
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then FAILED+=("$name (timed out after ${limit} s)")
    elif [ "$rc" -ne 0 ]; then FAILED+=("$name (exit $rc)"); fi
}

if [ "$DRY" = 1 ]; then
    ARCH=cpu
    SHELL_DX=(0.008 0.006 0.005); SHELL_STEPS=(3 3 3)      # ~600, 1.4k, 2.5k particles
    IMPACT=("coarse:2 mm" "fine:1.5 mm"); IMPACT_START="8 us"; IMPACT_STEPS=3
    AGREE=(--arch cpu --candidate-unbatched --dx "2 mm" --steps 20)
    echo "gpu_check: CPU DRY RUN (tiny sizes, --arch cpu): tests the sequence, measures nothing"
else
    ARCH=cuda
    # 38,808 particles at dx = 0.002, counts scale as dx^-3: 0.001 -> 309,660;
    # 0.0005 -> 2,479,404; 0.00025 -> 19,837,796 (counted with bench.shell_lattice)
    SHELL_DX=(0.001 0.0005 0.00025); SHELL_STEPS=(50 30 10)
    IMPACT=("coarse:0.5 mm" "fine:0.36 mm"); IMPACT_START="30 us"; IMPACT_STEPS=50
    AGREE=(--arch cuda --dx "1 mm" --steps 50)
fi

say "(a) install"
if "$PY" -c "import taichi, meshio, dill" >/dev/null 2>&1; then
    echo "taichi, meshio and dill import already: install step skipped"
else
    [ -n "$WHEELS" ] && [ -d "$WHEELS" ] || die "taichi is not importable and no wheels folder was given (tools/gpu_check.sh WHEELS_DIR [OUT_DIR])"
    SITE=${GPU_CHECK_SITE:-/tmp/gpu_check_site}
    "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
        --find-links "$WHEELS" --target "$SITE" taichi meshio dill || die "pip install from $WHEELS"
    export PYTHONPATH="$SITE${PYTHONPATH:+:$PYTHONPATH}"
    "$PY" -c "import taichi, meshio, dill, numpy, h5py, rich, colorama" \
        || die "installed, but the imports fail (taichi needs numpy, rich, colorama; the project h5py)"
fi
"$PY" -c "import taichi, numpy, h5py; print('taichi', taichi.__version__, '| numpy', numpy.__version__, '| h5py', h5py.__version__)" 2>&1 | grep -v '^\[Taichi\]'

say "(b) device"
if [ "$DRY" = 1 ]; then
    nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null \
        || echo "nvidia-smi: no NVIDIA GPU here (dry run: not needed)"
else
    nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader \
        || die "no NVIDIA GPU (nvidia-smi failed); tools/gpu_check.sh --cpu-dry-run runs the sequence on the CPU"
fi
"$PY" -c "
import sys
from taichi_sph.solver import runtime
from taichi_sph.errors import BackendError
try:
    runtime.init('$ARCH', 'f32')
except BackendError as error:
    sys.exit(f'taichi: --arch $ARCH not available: {error}')
print('taichi arch obtained:', runtime.obtained_arch())
" 2>&1 | grep -v '^\[Taichi\]' || die "Taichi cannot run on $ARCH (no CUDA?); --cpu-dry-run runs the sequence on the CPU"

say "(c) elastic shells: hybrid and classic, f32, h = 1.5 dx, --arch $ARCH"
for i in "${!SHELL_DX[@]}"; do
    run_step "shells dx=${SHELL_DX[$i]}" 100 "$PY" -m taichi_sph bench --case shells --arch "$ARCH" \
        --schemes hybrid,classic --h-factors 1.5 --precision f32 --dx "${SHELL_DX[$i]}" \
        --steps "${SHELL_STEPS[$i]}" --warmup 3 --profile-calls 1 --json "$OUT_DIR/shells_$i.json"
done

say "(d) impact: the cube from a checkpoint at $IMPACT_START, --arch $ARCH"
for level in "${IMPACT[@]}"; do
    run_step "impact ${level%%:*}" 80 "$PY" -m taichi_sph bench --case impact --arch "$ARCH" \
        --dx "${level#*:}" --start-time "$IMPACT_START" --steps "$IMPACT_STEPS" --warmup 3 \
        --profile-calls 1 --json "$OUT_DIR/impact_${level%%:*}.json"
done

say "(e) particle-steps/s and device bytes per particle"
"$PY" - "$OUT_DIR" <<'EOF'
import glob, json, os, sys
print(f"{'file':>18}  {'case':>6}  {'scheme':>8}  {'dx mm':>6}  {'particles':>10}  {'arch':>6}  "
      f"{'p-steps/s':>10}  {'dev B/p':>7}  failed  plastic")
for path in sorted(glob.glob(os.path.join(sys.argv[1], "*.json"))):
    if os.path.basename(path).startswith("agreement"):
        continue
    for r in json.load(open(path)).get("rows", []):
        name = os.path.basename(path)
        if "error" in r:
            print(f"{name:>18}  {r.get('case', '-'):>6}  {r['scheme']:>8}  FAILED: {r['error'][:200]}")
            continue
        activity = (f"  {r['failed_fraction']:.4f}  {r['plastic_fraction']:.4f}"
                    if "failed_fraction" in r else "")
        print(f"{name:>18}  {r['case']:>6}  {r['scheme']:>8}  {1e3 * r['dx']:6.3g}  "
              f"{r['particles']:10d}  {r['arch']:>6}  {r['particle_steps_per_s']:10.3e}  "
              f"{r['device_bytes_per_particle']:7.0f}{activity}")
EOF

say "(f) agreement with a CPU reference run"
run_step "agreement" 120 "$PY" tools/gpu_agreement.py "${AGREE[@]}" --json "$OUT_DIR/agreement.json"

say "done in $SECONDS s; JSON in $OUT_DIR"
if [ "${#FAILED[@]}" -gt 0 ]; then
    printf 'gpu_check: FAILED steps:\n'; printf '  %s\n' "${FAILED[@]}"
    exit 1
fi
echo "gpu_check: every step ran"
