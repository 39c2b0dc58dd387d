# Acknowledgement of a MapPacket (ok false: rejected, the sender falls back to a full map).
Header header
string sender       # prefix of the acknowledging robot
string receiver     # prefix of the robot that sent the packet
string source       # the packet's stream: prefix of the robot whose map it carried
uint32 seq
bool ok
