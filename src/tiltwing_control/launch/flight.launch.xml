<launch>
  <!-- The whole flight graph: the plant (one argument: sim or hal) and the control stack.
       ros2 launch tiltwing_control flight.launch.xml                 (simulated plant)
       ros2 launch tiltwing_control flight.launch.xml plant:=hal      (hardware / emulators)
       ros2 launch tiltwing_control flight.launch.xml namespace:=robot1 -->
  <arg name="plant" default="sim" description="sim (tiltwing_sim) or hal (tiltwing_hal)"/>
  <arg name="namespace" default="" description="namespace of every node of the graph"/>
  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <include file="$(find-pkg-share tiltwing_control)/launch/plant.launch.xml">
      <arg name="plant" value="$(var plant)"/>
    </include>
    <!-- control_<plant>.yaml: use_sim_time on the simulated plant, wall time on hardware. -->
    <node pkg="tiltwing_control" exec="wing_sync" name="wing_sync" output="screen">
      <param from="$(find-pkg-share tiltwing_control)/config/control.yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
    </node>
    <node pkg="tiltwing_control" exec="mode_manager" name="mode_manager" output="screen">
      <param from="$(find-pkg-share tiltwing_control)/config/control.yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
    </node>
    <node pkg="tiltwing_control" exec="dihedral_servo" name="dihedral_servo" output="screen">
      <param from="$(find-pkg-share tiltwing_control)/config/control.yaml"/>
      <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
    </node>
  </group>
</launch>
