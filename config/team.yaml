# Team-layer parameters for one robot, loaded into its namespace by launch/robot.launch
# (each block becomes the private parameters of the node with that name).
robot_table:
  quality_threshold: 80.0   # [%] link quality at or above which a teammate is in state 1
  hysteresis: 5.0           # [% points] state 1 -> 0 only below quality_threshold - hysteresis
  hold_time: 30.0           # [s] in state 0 this long -> teammate departed (topics torn down);
                            #     olsrd itself needs ~30-45 s to converge and to drop a lost link
  poll_rate: 1.0            # [Hz] olsrd txtinfo/jsoninfo polling (wall clock)
  olsrd_timeout: 1.0        # [s] hard limit of one olsrd request
map_exchange:
  exchange_timeout: 30.0    # [s] minimum time between two exchanges with the same teammate
  check_rate: 2.0           # [Hz] how often due exchanges are looked for
  pose_rate: 5.0            # [Hz] own pose published for teammates
  transport_port: 11411     # multi-master mode: TCP port of the exchange transport
filter:
  margin: 0.1               # [m] added to a teammate's body radius
  pose_timeout: 1.0         # [s] teammate poses older than this are not used
merger:
  resolution: 0.05          # [m/cell] global map resolution (the seed used 0.04 and 0.01)
  merge_rate: 0.5           # [Hz] global map re-render rate
  align:
    detector: orb           # orb or sift
    min_acceptance: 0.9     # Birk & Carpin acceptance index needed on the overlap
  history:
    rotation_tolerance: 3.0     # [deg] a new transform must agree with the accepted one
    translation_tolerance: 0.3  # [m]
    confirm: 2                  # agreeing transforms needed before the first acceptance
