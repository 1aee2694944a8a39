# Measured state of the shaft centre: the paper's state x = [delta_x, d(delta_x)/dt, delta_y, d(delta_y)/dt].
# Arrays follow the sensor_msgs/JointState convention: receivers check their lengths.
std_msgs/Header header
# Displacement of the shaft centre from the bearing centre, [delta_x, delta_y], m. Length 2.
float64[] displacement
# Velocity of the shaft centre, [d(delta_x)/dt, d(delta_y)/dt], m/s. Length 2, or 0 where the rig
# measures displacement only (the controller then estimates the velocity).
float64[] velocity
