# Absolute pressure at the inputs of the four capillary restrictors, P_s1..P_s4, Pa. Length 4.
# Recess i pushes the shaft with F_i = beta * A_e * P_si: recess 1 towards -x, 2 towards -y, 3 towards +x, 4 towards +y (paper Eq. 1).
# Used for the measured pressures (/bearing/recess_pressure) and for the commanded ones (/controller/pressure_command).
std_msgs/Header header
float64[] pressure
