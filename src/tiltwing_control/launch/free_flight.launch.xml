<launch>
  <!-- Closed-loop free flight through the whole graph on the simulated plant: the body 1 m up
       in the launch cradle (config/sim_free_flight.yaml), the attitude controller on, the
       wings' split-cycle roll (config/control_free_flight.yaml). Request HOVER to take off:
       ros2 launch tiltwing_control free_flight.launch.xml
       ros2 service call /mode_manager/set_mode tiltwing_msgs/srv/SetMode "{mode: 1}"
       The controller tolerates only a few ms of command latency (docs/flight_control.md), so
       the simulation runs at a quarter of real time by default: every node is on its clock. -->
  <arg name="real_time_factor" default="0.25"
       description="simulated s per wall s; the graph's command latency shrinks with it in simulated time"/>
  <arg name="seed" default="0" description="random seed of the plant's noise"/>
  <include file="$(find-pkg-share tiltwing_control)/launch/flight.launch.xml">
    <arg name="plant" value="sim"/>
    <arg name="flight_control" value="true"/>
    <arg name="plant_mode" value="free"/>
    <arg name="overrides" value="$(find-pkg-share tiltwing_sim)/config/sim_free_flight.yaml"/>
    <arg name="real_time_factor" value="$(var real_time_factor)"/>
    <arg name="seed" value="$(var seed)"/>
  </include>
</launch>
