# One entry of the robot table (seed Table 3.2) as seen by one robot.
int8 SELF=-1        # this entry is the robot itself
int8 LOW_LINK=0     # teammate known but link missing or below quality threshold
int8 GOOD_LINK=1    # teammate reachable with link quality >= threshold

string prefix        # robot namespace / frame prefix, e.g. robot_1
string ip            # IPv4 address from the robot table
int8 state           # SELF, LOW_LINK or GOOD_LINK
bool discovered      # seen in olsrd's tables since start (and not departed)
float32 link_quality # [%] 0..100, 100 * LQ * NLQ (= 100 / ETX); 0 if no link
float32 lq           # olsrd link quality (from the teammate to us), 0..1
float32 nlq          # olsrd neighbour link quality (from us to the teammate), 0..1
float32 etx          # expected transmission count (inf when INFINITE)
time last_seen       # last time the teammate appeared in olsrd's tables
