# The voltages the four valves hold from one sample of the I/O target on, as the host tells them: the newest
# command the host sent before the sample arrived. V. NaN while the target applies its own safe voltages: the host
# sent safe ones, or the sample's flag bit 1 says the target did not apply the host's (a stale command, its watchdog).
# header.stamp is the sample's (as on /bearing/state); sample is the target's sample counter, so that a record
# puts each sample at its place on the target's clock even where the host published late or superseded some.
# margin: s from when that command had left (its sendto returned) to the sample's arrival. Within the link's two
# transit times the command may have reached the target only after it took the sample (then it acts a sample
# later); 0 when a newer command was being sent as the sample arrived (which of the two it holds is not known).
std_msgs/Header header
uint32 sample
float64 margin
float64[] voltage
