#!/usr/bin/env bash
# A user's install: build the wheel, install it into a fresh virtualenv (torch first, the CPU build), and from a
# directory outside the checkout run a debug=cpu training run, flowrl-eval of it and flowrl-plot (~3 minutes).
#   .ci/wheel_smoke.sh
# WHEEL_SMOKE_DEPS=<site-packages> takes the dependencies from an existing environment instead of the package
# indexes (offline machines); the wheel itself is still the one built here.
set -euo pipefail
unset PYTHONPATH   # the installed wheel, not a source tree, must answer the imports
cd "$(dirname "$0")/.."
root=$PWD
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -m pip wheel . --no-deps -q -w "$work/dist"
python3 -m venv "$work/venv"
. "$work/venv/bin/activate"
if [[ -n "${WHEEL_SMOKE_DEPS:-}" ]]; then
  site=$(python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
  echo "$WHEEL_SMOKE_DEPS" > "$site/_smoke_deps.pth"   # plain path: the source tree's editable hook is not run
  pip install -q --no-deps --ignore-installed "$work"/dist/flowrl-*.whl   # not the environment's own flowrl
else
  pip install -q --upgrade pip
  pip install -q torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
  pip install -q "$work"/dist/flowrl-*.whl
fi
cd "$work"
python -c "import flowrl, sys; p = flowrl.__file__; sys.exit(0 if p.startswith('$work/venv') else f'flowrl imported from {p}, not the wheel')"
export MUJOCO_GL=${MUJOCO_GL:-egl} WANDB_MODE=offline
flowrl-train --help > help.txt && grep -q "^input: " help.txt
flowrl-flow-train --help > flow_help.txt && grep -q "^schedule: " flow_help.txt
flowrl-flow-eval --help > /dev/null && flowrl-flow-data --help > /dev/null
flowrl-compare --help > compare_help.txt && grep -q "^plan: " compare_help.txt
flowrl-train env=chaser2d input=diff debug=cpu run_name=smoke eval.video=false
run=outputs/debug/smoke   # debug=cpu runs live under outputs/debug/
flowrl-eval run_dir=$run episodes=4 policies=[agent,uniform]
test -s $run/eval.json
flowrl-plot sweep_dir=$run
ls $run/plots/*.png > /dev/null
echo "wheel smoke: OK (from $work, not $root)"
