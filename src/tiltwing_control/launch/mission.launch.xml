<launch>
  <!-- The paper's exemplary mission (its Fig. 1) flown through the whole graph: take-off into
       hover, manoeuvres in hover, directional flight, glide, hover again, landing. The mission
       client drives the graph only through mode_manager/set_mode and the control topics, as a
       person would from the CLI, and writes its report to out_dir.
       ros2 launch tiltwing_control mission.launch.xml                    (simulated plant)
       ros2 launch tiltwing_control mission.launch.xml quick:=true        (short holds)
       ros2 launch tiltwing_control mission.launch.xml mcap:=out/mission/mission.mcap   (+ MCAP recording)
       On the default simulated plant (plant_mode rig) the body is held on the load cell;
       free flight does not hold hover yet (docs/flight_control.md). -->
  <arg name="plant" default="sim" description="sim (tiltwing_sim) or hal (tiltwing_hal)"/>
  <arg name="out_dir" default="out/mission" description="report folder (CSV, summary, plots)"/>
  <arg name="quick" default="false" description="true: every hold shortened (the launch test)"/>
  <arg name="real_time_factor" default="0.5"
       description="simulated plant: simulated s per wall s (every node runs on the sim clock); 0.5 keeps the glide servo's command path inside its latency margin on a 2-core machine (docs/mission.md)"/>
  <arg name="glide_airspeed_mps" default="6.0"
       description="free stream of the glide phase (the paper's fan: 6 m/s), set on the sim's wind_mps; 0: still air"/>
  <arg name="mcap" default="none"
       description="MCAP file the mission client records every message it received and sent into (ros2 bag info, Foxglove); none: no recording"/>
  <include file="$(find-pkg-share tiltwing_control)/launch/flight.launch.xml">
    <arg name="plant" value="$(var plant)"/>
  </include>
  <node pkg="tiltwing_control" exec="mission" name="mission" output="screen" on_exit="shutdown"
        args="--out $(var out_dir) --glide-airspeed-mps $(var glide_airspeed_mps) --mcap $(var mcap)" unless="$(var quick)">
    <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
  </node>
  <node pkg="tiltwing_control" exec="mission" name="mission" output="screen" on_exit="shutdown"
        args="--out $(var out_dir) --glide-airspeed-mps $(var glide_airspeed_mps) --mcap $(var mcap) --quick" if="$(var quick)">
    <param from="$(find-pkg-share tiltwing_control)/config/control_$(var plant).yaml"/>
  </node>
</launch>
