#!/usr/bin/env bash
# The main job: the simulated rig through the paper's throttle and tilt experiments, run
# over ROS from the package's launch file; plots and tables go to out/rig_experiments/.
# Sets up whatever is missing first. Extra NAME:=VALUE arguments go to the launch file.
cd "$(dirname "$0")/.." || exit 1
# shellcheck source=setup.sh
source scripts/setup.sh || exit 1
if command -v ros2 >/dev/null 2>&1 && ros2 launch --help >/dev/null 2>&1; then
    exec ros2 launch tiltwing_sim rig_experiments.launch.xml "$@"
fi
exec "$TILTWING_PYTHON" -m tiltwing_common.launch_xml tiltwing_sim rig_experiments.launch.xml "$@"
