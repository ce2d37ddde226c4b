# shellcheck shell=bash
# Project environment: sourced by ./auv. Defines auv_setup, which
#   1. makes a virtual environment with the pinned dependencies (once),
#   2. colcon-builds the packages of ros2_ws whose sources changed,
#   3. exports the environment the nodes, scripts and tests run in,
#   4. compiles the vehicle model's kernel into its cache (when it changed).
# Everything it creates stays inside the repository (.venv, ros2_ws/{build,install,log}).

_auv_log() { echo "[auv] $*" >&2; }

_auv_hash_files() {  # sha256 over the names and contents of the given files/dirs
  find "$@" -type f ! -path '*/__pycache__/*' ! -name '*.pyc' -print0 2>/dev/null \
    | LC_ALL=C sort -z | xargs -0 sha256sum | sha256sum | cut -c1-64
}

_auv_pick_python() {
  local py
  for py in python3.12 python3.11 python3; do
    if command -v "$py" >/dev/null 2>&1 &&
       "$py" -c 'import sys; sys.exit(0 if sys.version_info[:2] in ((3, 11), (3, 12)) else 1)' 2>/dev/null; then
      echo "$py"; return 0
    fi
  done
  _auv_log "error: Python 3.11 or 3.12 is required (ROS 2 Jazzy wheels exist for those)"; return 1
}

# The Jazzy wheels' exported CMake targets name the Python include directory of the
# machine that built them (/opt/python/cp3XX-cp3XX/...). Point them at this venv.
_auv_fix_wheel_cmake_paths() {
  local venv="$1" pyinc npinc files
  pyinc="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  npinc="$("$venv/bin/python" -c 'import numpy; print(numpy.get_include())')"
  files="$(grep -rlE '/opt/python/cp3[0-9]+-cp3[0-9]+' "$venv/share" --include='*.cmake' 2>/dev/null || true)"
  if [ -n "$files" ]; then
    # shellcheck disable=SC2086
    sed -i -E "s#/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+#${pyinc}#g; s#/opt/python/cp3[0-9]+-cp3[0-9]+/lib/python3\.[0-9]+/site-packages/numpy/_core/include#${npinc}#g" $files
  fi
}

_auv_make_venv() {
  local mode="$1" venv="$2" stamp="$3" py t0
  t0=$(date +%s)
  py="$(_auv_pick_python)"
  rm -rf "$venv"
  if [ "$mode" = system ]; then
    _auv_log "setting up $venv on top of the sourced ROS 2 $ROS_DISTRO (first run only)"
    "$py" -m venv --system-site-packages "$venv"
  else
    _auv_log "setting up $venv with ROS 2 Jazzy wheels from PyPI (first run only, about a minute)"
    "$py" -m venv "$venv"
  fi
  local reqs=(-r "$AUV_ROOT/requirements/python.txt")
  if [ "$mode" = wheels ]; then
    reqs+=(-r "$AUV_ROOT/requirements/ros-jazzy.txt")
  elif ! command -v colcon >/dev/null 2>&1; then
    reqs+=(colcon-common-extensions)
  fi
  local piplog="$venv/pip-install.log"
  if ! "$venv/bin/python" -m pip install --disable-pip-version-check \
      -c "$AUV_ROOT/requirements/constraints.txt" "${reqs[@]}" > "$piplog" 2>&1; then
    grep -v '^WARNING: Location' "$piplog" | tail -n 30 >&2
    _auv_log "error: pip install failed, full log in $piplog"; return 1
  fi
  [ "$mode" = wheels ] && _auv_fix_wheel_cmake_paths "$venv"
  echo "$AUV_REQ_HASH" > "$stamp"
  _auv_log "virtual environment ready in $(( $(date +%s) - t0 )) s"
}

_auv_build() {
  local ws="$AUV_ROOT/ros2_ws" changed=() pkg h stampdir t0
  stampdir="$ws/build/.auv-stamps"
  for pkg in "$ws"/src/*/; do
    pkg="$(basename "$pkg")"
    [ -f "$ws/src/$pkg/package.xml" ] || continue
    h="$(_auv_hash_files "$ws/src/$pkg")-$AUV_REQ_HASH"
    if [ ! -d "$ws/install/$pkg" ] || [ "$(cat "$stampdir/$pkg" 2>/dev/null)" != "$h" ]; then
      changed+=("$pkg")
    fi
  done
  [ ${#changed[@]} -eq 0 ] && return 0
  t0=$(date +%s)
  _auv_log "colcon build: ${changed[*]}"
  local logf="$ws/log/auv-colcon-build.log"
  mkdir -p "$ws/log" "$stampdir"
  if ! (cd "$ws" && colcon build --symlink-install --event-handlers console_direct- \
          --packages-select "${changed[@]}" > "$logf" 2>&1); then
    tail -n 40 "$logf" >&2
    _auv_log "error: colcon build failed, full log in $logf"
    return 1
  fi
  for pkg in "${changed[@]}"; do
    echo "$(_auv_hash_files "$ws/src/$pkg")-$AUV_REQ_HASH" > "$stampdir/$pkg"
  done
  _auv_log "colcon build finished in $(( $(date +%s) - t0 )) s"
}

# The vehicle model's compiled kernel (utm_auv_sim/model_kernel.py, numba): compiled here,
# once, into numba's on-disk cache beside it (utm_auv_sim/__pycache__, the same folder
# whether the package is imported from the source tree or through the colcon install
# space, whose build/utm_auv_sim/utm_auv_sim is a link to it), so that no run pays for
# it; again when the kernel or the dependencies change, or the cache is gone. Without
# numba the set-up fails here.
_auv_compile_kernel() {
  local src="$AUV_ROOT/ros2_ws/src/utm_auv_sim/utm_auv_sim" stamp h t0
  stamp="$AUV_ROOT/ros2_ws/build/.auv-stamps/model_kernel"
  h="$(_auv_hash_files "$src/model_kernel.py")-$AUV_REQ_HASH"
  if [ "$(cat "$stamp" 2>/dev/null)" = "$h" ] && \
     compgen -G "$src/__pycache__/model_kernel.*.nbi" >/dev/null; then
    return 0
  fi
  t0=$(date +%s)
  _auv_log "compiling the model kernel (numba; cached in $src/__pycache__)"
  if ! python -c 'from utm_auv_sim import model_kernel; model_kernel.compile_all()'; then
    _auv_log "error: the model kernel did not compile (numba missing? requirements/python.txt pins it)"
    return 1
  fi
  mkdir -p "$(dirname "$stamp")"
  echo "$h" > "$stamp"
  _auv_log "model kernel compiled in $(( $(date +%s) - t0 )) s"
}

auv_setup() {
  AUV_ROOT="${AUV_ROOT:-$ROOT}"
  export AUV_ROOT
  local mode venv
  if [ "${ROS_DISTRO:-}" = jazzy ]; then
    mode=system; venv="$AUV_ROOT/.venv-system"; AUV_ROS_SOURCE="system ROS 2 jazzy"
  else
    mode=wheels; venv="$AUV_ROOT/.venv"; AUV_ROS_SOURCE="PyPI wheels"
  fi
  AUV_REQ_HASH="$(_auv_hash_files "$AUV_ROOT/requirements")-$mode"
  if [ "$(cat "$venv/.auv-stamp" 2>/dev/null)" != "$AUV_REQ_HASH" ]; then
    _auv_make_venv "$mode" "$venv" "$venv/.auv-stamp"
  fi
  export VIRTUAL_ENV="$venv" AUV_VENV="$venv" AUV_ROS_SOURCE
  export PATH="$venv/bin:$PATH"
  if [ "$mode" = wheels ]; then
    export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
    export CMAKE_PREFIX_PATH="$venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  fi
  _auv_build
  set +u
  # shellcheck disable=SC1091
  source "$AUV_ROOT/ros2_ws/install/local_setup.bash"
  set -u
  # The pure-Python packages are used straight from the source tree (edits are live).
  export PYTHONPATH="$AUV_ROOT/ros2_ws/src/utm_auv_campaign:$AUV_ROOT/ros2_ws/src/utm_auv_common:$AUV_ROOT/ros2_ws/src/utm_auv_sim:$AUV_ROOT/ros2_ws/src/utm_auv_control:$AUV_ROOT/ros2_ws/src/utm_auv_guidance:$AUV_ROOT/ros2_ws/src/utm_auv_bringup${PYTHONPATH:+:$PYTHONPATH}"
  # The project's Fast DDS profile (utm_auv_common/dds.py: reliable repairs in ~0.1 s)
  # for every process started from here, unless a site profile is set.
  if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ] && [ -z "${FASTDDS_DEFAULT_PROFILES_FILE:-}" ]; then
    export FASTRTPS_DEFAULT_PROFILES_FILE="$AUV_ROOT/ros2_ws/src/utm_auv_common/utm_auv_common/fastdds_profile.xml"
    export FASTDDS_DEFAULT_PROFILES_FILE="$FASTRTPS_DEFAULT_PROFILES_FILE"
  fi
  export UTM_AUV_ENV="$AUV_ROOT"
  _auv_compile_kernel
}
