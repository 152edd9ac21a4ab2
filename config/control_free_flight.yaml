# wing_sync settings for closed-loop free flight (flight.launch.xml loads this after
# control.yaml and control_<plant>.yaml when flight_control:=true). The attitude controller's
# gains (control_attitude.yaml) route its yaw loop to the mixer's roll channel, which must
# reach the motors as the phase-locked split-cycle modulation at the phase identified in free
# flight (docs/flight_control.md, "Hover design"; bench/identify_free_flight.py). On the rig
# the same modulation needs the rig's phase (210 deg, control.yaml), so this is not the default.
/**/wing_sync:
  ros__parameters:
    sync.roll_actuation: split_cycle
    sync.split_cycle_phase_rad: 1.5707963267948966     # 90 deg: the free-flight phase
    sync.split_cycle_gain: 10.0                        # amplitude per unit of (u_l-u_r)/2
# The mode manager's take-off ramp of the free-flight harness the gains were tuned with: a
# 1 s ramp leaves the attitude loops a different start (docs/flight_control.md).
/**/mode_manager:
  ros__parameters:
    modes.spin_up_s: 0.5
