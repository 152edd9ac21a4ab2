#!/usr/bin/env bash
# The main job: the simulated rig through the paper's throttle and tilt experiments, run
# over ROS from the package's launch file; plots and tables go to out/rig_experiments/.
# Sets up whatever is missing first. Extra NAME:=VALUE arguments go to the launch file.
# The launch file is read by tiltwing_common.launch_xml in both worlds, because it returns
# the experiment client's exit code (`ros2 launch` exits 0 even when a node failed);
# `ros2 launch tiltwing_sim rig_experiments.launch.xml` runs the same graph interactively.
cd "$(dirname "$0")/.." || exit 1
# shellcheck source=setup.sh
source scripts/setup.sh || exit 1
exec "$TILTWING_PYTHON" -m tiltwing_common.launch_xml tiltwing_sim rig_experiments.launch.xml "$@"
