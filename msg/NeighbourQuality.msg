string ip          # neighbour IPv4 address
float32 quality    # [%] link quality 0..100
