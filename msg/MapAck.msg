# Acknowledgement of a MapPacket (ok false: rejected, the sender falls back to a full map).
Header header
string sender       # prefix of the acknowledging robot
string receiver     # prefix of the robot that sent the packet
uint32 seq
bool ok
