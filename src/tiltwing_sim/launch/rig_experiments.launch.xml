<launch>
  <!-- The paper's throttle and tilt series on the simulated rig, over ROS (main job, issue 2).
       ros2 launch tiltwing_sim rig_experiments.launch.xml out_dir:=out/rig_experiments -->
  <arg name="out_dir" default="out/rig_experiments" description="where CSV, tables and plots go"/>
  <arg name="quick" default="false" description="true: a short series (used by the tests)"/>
  <arg name="real_time_factor" default="4.0" description="simulated s per wall s"/>
  <include file="$(find-pkg-share tiltwing_sim)/launch/sim.launch.xml">
    <arg name="plant_mode" value="rig"/>
    <arg name="motor_model" value="dc"/>
    <arg name="real_time_factor" value="$(var real_time_factor)"/>
    <arg name="overrides" value="$(find-pkg-share tiltwing_sim)/config/sim_rig_experiments.yaml"/>
  </include>
  <node pkg="tiltwing_sim" exec="rig_experiments" name="rig_experiments" output="screen" on_exit="shutdown"
        args="--out $(var out_dir)" unless="$(var quick)"/>
  <node pkg="tiltwing_sim" exec="rig_experiments" name="rig_experiments" output="screen" on_exit="shutdown"
        args="--out $(var out_dir) --quick" if="$(var quick)"/>
</launch>
