# wifi_comm-style neighbour list (seed Figure 3.6), published at 1 Hz.
Header header
string self_ip
NeighbourQuality[] neighbours
