# Current flight mode of the mode manager (published transient-local on /flight_mode).
# target_mode equals mode when no transition is under way.

uint8 IDLE=0
uint8 HOVER=1
uint8 DIRECTIONAL=2
uint8 GLIDE=3

std_msgs/Header header
uint8 mode
uint8 target_mode
