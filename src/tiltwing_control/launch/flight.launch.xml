<launch>
  <!-- The whole flight graph: the plant (one argument: sim or hal) and the control stack.
       ros2 launch tiltwing_control flight.launch.xml                 (simulated plant)
       ros2 launch tiltwing_control flight.launch.xml plant:=hal      (hardware / emulators)
       ros2 launch tiltwing_control flight.launch.xml namespace:=robot1 -->
  <arg name="plant" default="sim" description="sim (tiltwing_sim) or hal (tiltwing_hal)"/>
  <arg name="namespace" default="" description="namespace of every node of the graph"/>
  <arg name="flight_control" default="false"
       description="true: start attitude_controller (closed-loop flight; not yet able to hold hover, docs/flight_control.md); false: control/wrench_command comes from you"/>
  <arg name="realtime_priority" default="0"
       description="SCHED_FIFO priority of wing_sync (the sample -> motor command chain), 1-99; 0: normal scheduling (needs root or CAP_SYS_NICE; docs/performance.md)"/>
  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <include file="$(find-pkg-share tiltwing_control)/launch/plant.launch.xml">
      <arg name="plant" value="$(var plant)"/>
    </include>
    <!-- control_<plant>.yaml: use_sim_time on the simulated plant, wall time on hardware. -->
    <node pkg="tiltwing_control" exec="wing_sync" name="wing_sync" output="screen" unless="$(var flight_control)">
      <param from="$(find-pkg-share tiltwing_control)/config/control.yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
      <param name="realtime_priority" value="$(var realtime_priority)"/>
    </node>
    <!-- Closed-loop free flight: roll reaches the motors as the phase-locked split-cycle
         modulation at its free-flight phase (control_free_flight.yaml). -->
    <node pkg="tiltwing_control" exec="wing_sync" name="wing_sync" output="screen" if="$(var flight_control)">
      <param from="$(find-pkg-share tiltwing_control)/config/control.yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_free_flight.yaml"/>
      <param name="realtime_priority" value="$(var realtime_priority)"/>
    </node>
    <node pkg="tiltwing_control" exec="mode_manager" name="mode_manager" output="screen" unless="$(var flight_control)">
      <param from="$(find-pkg-share tiltwing_control)/config/control.yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
    </node>
    <node pkg="tiltwing_control" exec="mode_manager" name="mode_manager" output="screen" if="$(var flight_control)">
      <param from="$(find-pkg-share tiltwing_control)/config/control.yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_free_flight.yaml"/>
    </node>
    <node pkg="tiltwing_control" exec="dihedral_servo" name="dihedral_servo" output="screen">
      <param from="$(find-pkg-share tiltwing_control)/config/control.yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
    </node>
    <!-- Flight control (cascaded attitude/rate loops, altitude and horizontal hold) ->
         control/wrench_command for the mode manager's mixers; gains in control_attitude.yaml. -->
    <node pkg="tiltwing_control" exec="attitude_controller" name="attitude_controller" output="screen"
          if="$(var flight_control)">
      <param from="$(find-pkg-share tiltwing_control)/config/control_attitude.yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
    </node>
  </group>
</launch>
