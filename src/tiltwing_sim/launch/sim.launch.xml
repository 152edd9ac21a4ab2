<launch>
  <!-- The simulated plant alone (issue 2's rig and free-flight simulation).
       ros2 launch tiltwing_sim sim.launch.xml plant_mode:=free real_time_factor:=0 -->
  <arg name="plant_mode" default="rig" description="rig (body fixed, load-cell wrenches) or free (6-DOF)"/>
  <arg name="motor_model" default="dc" description="dc (BLDC + gear train) or ideal (constant frequency)"/>
  <arg name="real_time_factor" default="1.0" description="simulated s per wall s; 0 = as fast as possible"/>
  <arg name="seed" default="0" description="random seed (noise models)"/>
  <arg name="overrides" default="$(find-pkg-share tiltwing_sim)/config/sim.yaml"
       description="a further parameter file applied after config/sim.yaml"/>
  <node pkg="tiltwing_sim" exec="sim_node" name="sim" output="screen">
    <param from="$(find-pkg-share tiltwing_sim)/config/sim.yaml"/>
    <param from="$(var overrides)"/>
    <param name="plant_mode" value="$(var plant_mode)"/>
    <param name="motor_model" value="$(var motor_model)"/>
    <param name="real_time_factor" value="$(var real_time_factor)"/>
    <param name="seed" value="$(var seed)"/>
  </node>
</launch>
