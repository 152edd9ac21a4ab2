<launch>
  <!-- The plant, chosen by one argument: the simulator or the hardware (HAL).
       Both speak the same plant boundary (docs/interfaces.md).
       ros2 launch tiltwing_control plant.launch.xml plant:=hal -->
  <arg name="plant" default="sim" description="sim (tiltwing_sim) or hal (tiltwing_hal)"/>
  <include file="$(find-pkg-share tiltwing_$(var plant))/launch/$(var plant).launch.xml"/>
</launch>
