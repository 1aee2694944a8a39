# External load on the shaft (the paper's W at angle theta). Its force on the shaft is -W * [cos(theta), sin(theta)] (paper Eq. 1).
std_msgs/Header header
# W, N (>= 0).
float64 magnitude
# theta, angle between W and the +x axis, rad.
float64 angle
