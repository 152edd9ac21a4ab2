#!/usr/bin/env bash
# The main job: the paper's exemplary mission (take-off, hover manoeuvres, directional
# flight, glide, hover, landing) flown through the whole node graph on the simulated plant
# with its embedded defaults, over ROS, from the packages' launch files; the report (plots,
# CSV, summary table) goes to out/mission/. Sets up whatever is missing first. Extra
# NAME:=VALUE arguments go to the launch file (e.g. quick:=true, out_dir:=/tmp/m).
# The launch file is read by tiltwing_common.launch_xml in both worlds, because it returns
# the mission client's exit code (`ros2 launch` exits 0 even when a node failed);
# `ros2 launch tiltwing_control mission.launch.xml` runs the same graph interactively.
cd "$(dirname "$0")/.." || exit 1
# shellcheck source=setup.sh
source scripts/setup.sh || exit 1
exec "$TILTWING_PYTHON" -m tiltwing_common.launch_xml tiltwing_control mission.launch.xml "$@"
