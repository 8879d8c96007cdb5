# Lock-step bookkeeping: a participant has processed every step up to header.stamp and has
# published commands_sent commands in total. The machine does not move past next_step
# until every participant has acknowledged it.
std_msgs/Header header          # stamp = the step time that was processed (sim time)
string participant              # node name
builtin_interfaces/Time next_step   # the participant's next step time
uint64 commands_sent            # commands published by this participant so far
