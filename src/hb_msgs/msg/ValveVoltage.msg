# Input voltage of the four proportional pressure valves; valve i feeds recess i. V. Length 4.
std_msgs/Header header
float64[] voltage
