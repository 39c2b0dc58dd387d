# The partial maps a robot holds of others, each with its placement (mrslam map relaying).
# The merger publishes its own (``contributions``, poses in its map frame) for map_exchange to
# relay; map_exchange publishes what a teammate j sent (``<j>/maps``: j's own partial map first,
# via "" and the identity pose, then the maps j relays; poses in j's map frame; last, with an
# empty map (0 x 0), j's own placement of this robot's map frame, if j sent one for this
# robot's current map frame).
Header header                 # frame_id: the map frame the poses are in
MapContribution[] contributions
time map_began                # the map_load_time of the publisher's own map whose frame the poses
                              # are in (mrslam's SLAM node keeps it for a whole map; 0 unknown):
                              # map_exchange relays nothing placed in a map frame that has ended
