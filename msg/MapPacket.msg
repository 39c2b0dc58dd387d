# One map exchange packet (mrslam.exchange format: zlib full map or delta).
Header header
string sender       # prefix of the sending robot
string receiver     # prefix of the robot it is meant for
uint32 seq          # sender's sequence number for this receiver
uint8 kind          # 0 full map, 1 delta, 2 placement (of the receiver's map frame, no map)
uint8[] data        # the packet bytes
