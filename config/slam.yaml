# mrslam slam_node / slam_offline parameters (slam_gmapping names and defaults).
# Flat `key: value` scalars only: slam_offline's reader does not handle nesting or lists.
particles: 30            # number of particles
delta: 0.05              # map resolution [m/cell]
xmin: -100.0             # initial map extent [m]; the map grows when scans leave it
ymin: -100.0
xmax: 100.0
ymax: 100.0
maxUrange: 80.0          # beams are cut at this range for mapping and matching [m]
# maxRange: unset -> the laser's range_max - 0.01 (slam_gmapping); beams beyond it are ignored [m]
sigma: 0.05              # scan-matcher endpoint sigma [m^2]
kernelSize: 1            # endpoint search window [cells]
lstep: 0.05              # initial linear hill-climb step [m]
astep: 0.05              # initial angular hill-climb step [rad]
iterations: 5            # hill-climb step halvings
lsigma: 0.075            # beam likelihood sigma [m^2]
ogain: 3.0               # likelihood smoothing gain when normalising weights
lskip: 0                 # match one beam, skip lskip
minimumScore: 0.0        # minimum match score to trust the scan matcher
srr: 0.1                 # odometry error: translation from translation
srt: 0.2                 # odometry error: rotation from translation
str: 0.1                 # odometry error: translation from rotation
stt: 0.2                 # odometry error: rotation from rotation
linearUpdate: 1.0        # process a scan after this travel [m]
angularUpdate: 0.5       # process a scan after this rotation [rad]
temporalUpdate: -1.0     # process a scan after this time [s]; negative: off
resampleThreshold: 0.5   # resample when Neff < resampleThreshold * particles
llsamplerange: 0.01      # improved proposal: linear sampling half-range [m]
llsamplestep: 0.01       # improved proposal: linear sampling step [m]
lasamplerange: 0.005     # improved proposal: angular sampling half-range [rad]
lasamplestep: 0.005      # improved proposal: angular sampling step [rad]
occ_thresh: 0.25         # occupancy threshold of the published grid
map_update_interval: 5.0 # [s] node only: how often /map is published
throttle_scans: 1        # node only: process one scan out of this many
transform_publish_period: 0.05  # [s] node only: how often map->odom is published (0: never)
# tf_delay: unset -> transform_publish_period; node only: map->odom is stamped this far ahead [s]
crop_map: true           # publish only the known part of the map (slam_offline: false = --full-map)
odom_gap_max: 1.0        # [s] node only: scans in a longer gap of the odometry tf are skipped (<= 0: off)
scan_queue_size: 50      # node only: scans waiting for processing (slam_gmapping: 5)
threads: 2               # worker threads for per-particle steps (mrslam extension)
# mrslam extensions
sample_proposal: false   # true: draw from the improved proposal's Gaussian; false: take its mean
free_cell_check: false   # true: endpoint cells need a free cell in front (GMapping's intent; its code never applies it)
proposal_prior: false    # true: proposal samples and weight also weighted by the odometry prior (eq. 3.1); see README
match_refinement: false  # true: Gauss-Newton steps on the score after the hill climb; see README
proposal_at_match: false # true: the new pose is the scan matcher's optimum (GMapping's code), the K samples give the weight; see README
wide_search: true        # a wide search when even the best particle's scan fits poorly (score ratio below wide_search_ratio); see README
wide_search_ratio: 0.4   # score per matching beam below which it runs (1 = every beam fits)
wide_search_range: 1.0   # [m] half-width of its position window (about one linearUpdate of travel)
wide_search_angle: 0.8   # [rad] half-width of its heading window
calibrate_odometry: true # learn the odometry's systematic error (turn per metre, travel and turn scale) from the filter's corrections; the scans between updates (slam_offline) and map->odom (slam_node) follow the calibrated odometry; see README
calibrate_motion: false  # also move the particles by the calibrated odometry (worse on the robustness bench); see README
odometry_calibration_prior: 5.0  # ridge weight of "the odometry is right" [m^2, rad^2 of summed squared increments; 5 ~ ten 0.7 m updates]
