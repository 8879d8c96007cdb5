# Source this file (bash) to use the fpj workspace built by scripts/setup.sh:
#   source scripts/env.sh
# It activates .venv, sources the colcon install and keeps DDS on this machine.
_fpj_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$_fpj_root/install/setup.bash" ]; then
  echo "fpj: workspace not built yet; run: bash scripts/setup.sh" >&2
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_fpj_root/.venv/bin/activate"
# colcon's setup scripts read unset variables
set +u
# shellcheck disable=SC1091
source "$_fpj_root/install/setup.bash"
# the wheels' own packages (std_msgs, rmw, ...) live in the venv prefix
export AMENT_PREFIX_PATH="$AMENT_PREFIX_PATH:$_fpj_root/.venv"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# DDS stays on this machine; a domain of its own per shell unless one was chosen
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((100 + $$ % 100))}"
export FPJ_ROOT="$_fpj_root"
unset _fpj_root
# the workspace's command-line tools on PATH: fpj-bag, fpj-replay, fpj-sysid (fpj_tools), fpj-weld,
# fpj-campaign, fpj-faults, fpj-identify-force (fpj_studies); ros2 run finds them in the same
# folders (ros2 run fpj_tools fpj-bag ...)
export PATH="$FPJ_ROOT/install/fpj_tools/lib/fpj_tools:$FPJ_ROOT/install/fpj_studies/lib/fpj_studies:$PATH"
