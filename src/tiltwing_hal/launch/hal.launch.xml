<launch>
  <!-- The hardware side of the plant boundary: both wing-angle sensors and the PWM output.
       ros2 launch tiltwing_hal hal.launch.xml bus:=i2c        (on the robot)
       ros2 launch tiltwing_hal hal.launch.xml                 (register-level emulators) -->
  <arg name="bus" default="emulated" description="i2c (/dev/i2c-N via smbus2) or emulated (in-process emulators)"/>
  <arg name="sensor_rate_hz" default="1000.0" description="wing-angle sampling rate, Hz (at least 317)"/>
  <arg name="emulated_frequency_hz" default="10.0" description="emulated flapping frequency, Hz"/>
  <node pkg="tiltwing_hal" exec="wing_angle_sensor" name="left_wing_angle_sensor" output="screen">
    <param from="$(find-pkg-share tiltwing_hal)/config/hal_wing_angle_sensor.yaml"/>
    <param name="bus" value="$(var bus)"/>
    <param name="rate_hz" value="$(var sensor_rate_hz)"/>
    <param name="emulated_frequency_hz" value="$(var emulated_frequency_hz)"/>
    <param name="calibration_file" value="$(find-pkg-share tiltwing_hal)/config/hal_calibration_left.yaml"/>
  </node>
  <node pkg="tiltwing_hal" exec="wing_angle_sensor" name="right_wing_angle_sensor" output="screen">
    <param from="$(find-pkg-share tiltwing_hal)/config/hal_wing_angle_sensor.yaml"/>
    <param name="bus" value="$(var bus)"/>
    <param name="rate_hz" value="$(var sensor_rate_hz)"/>
    <param name="emulated_frequency_hz" value="$(var emulated_frequency_hz)"/>
    <param name="calibration_file" value="$(find-pkg-share tiltwing_hal)/config/hal_calibration_right.yaml"/>
  </node>
  <node pkg="tiltwing_hal" exec="actuator_output" name="actuator_output" output="screen">
    <param from="$(find-pkg-share tiltwing_hal)/config/hal_actuator_output.yaml"/>
    <param name="bus" value="$(var bus)"/>
  </node>
</launch>
