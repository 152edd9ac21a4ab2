# State of the wing-synchronisation PLL (published on /wing_sync/status).
# Phases are the flapping phase of each wing in [-pi, pi) rad, 0 at the upper stroke reversal
# (the clap); frequencies in Hz; phase_error_rad = wrap(left_phase_rad - right_phase_rad).

std_msgs/Header header
float64 left_frequency_hz
float64 right_frequency_hz
float64 left_phase_rad
float64 right_phase_rad
float64 phase_error_rad
bool locked
