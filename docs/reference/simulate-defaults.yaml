name: "simulate"  # run name (run folder prefix)
seed: 1  # seed of all randomness; same seed, same bytes
threads: 1  # worker threads, and the torch intra-op pool unless compute_threads.intra_op is set
log_level: info  # console and log file level
runs_dir: "experiments/runs"  # folder of run folders
run_folder: true  # write a run folder (config, command line, commit, log); false only for simulate
compute_threads:
  intra_op: 0  # torch intra-op threads (torch::set_num_threads); 0 = the top-level `threads`
  blas: 0  # OpenBLAS threads (openblas_set_num_threads); 0 = 1; keep intra_op*blas <= cores
out: "data/pick_place.h5"  # output HDF5 file (written atomically)
gzip_level: 4  # gzip level of image datasets
sim:
  scenario: pick_place  # simulated scenario: A pick_place, B grasp (depth camera)
  episodes: 467  # episodes to simulate (thesis §4: 467)
  rate_hz: 60  # Hz, sensor rate (Leap Motion precision mode: 60)
  scene:
    num_objects: 3  # graspable objects on the line (thesis Fig. 3.2a: 3)
    line_distance: [0.5, 0.6]  # m, distance of the object line's centre ahead of the start
    line_center_x: [-0.08, 0.08]  # m, lateral offset of the line centre
    line_angle_deg: [-15, 15]  # deg, rotation of the line about z
    object_spacing: [0.18, 0.26]  # m, centre distance of neighbouring objects
    object_radius: [0.025, 0.035]  # m, cylinder radius
    object_height: [0.08, 0.14]  # m, cylinder height
    obstacles_min: 1  # obstacles per scene, lower bound (BRIEF §3: 1-2)
    obstacles_max: 2  # obstacles per scene, upper bound
    p_blocking: 0.6  # probability that the first obstacle is placed on the straight path to the target
    obstacle_radius: [0.025, 0.04]  # m
    obstacle_progress: [0.2, 0.45]  # fraction of the way from start to the line where obstacles stand
    obstacle_x: [-0.22, 0.22]  # m, lateral position of free-standing obstacles
    goal_x_abs: [0.3, 0.4]  # m, |x| of the place goal (side chosen at random)
    goal_y: [0.05, 0.25]  # m, y of the place goal
    plane_height: 0.1  # m, fixed gripper height (thesis §3.1)
    gripper_radius: 0.03  # m, gripper footprint for obstacle clearance
  operator:
    style: default  # operator style applied on top of the keys below (docs/simulator.md, Operator styles); mixed = one of `styles` per episode
    styles: [default, cautious, fast, curved, tremor, delayed, drift]  # styles that style 'mixed' draws from, uniformly per episode
    duration_base_s: 0.2  # s, leg duration = (base + per_m * path length) * speed factor
    duration_per_m: 2  # s/m, see duration_base_s
    leg_duration_s: [1.5, 4]  # s, clamp of a leg's duration (BRIEF §3: 1.5-4 s with a Leap-style sensor, Bachmann 2015)
    speed_factor_sigma: 0.25  # per-operator duration factor s ~ LogNormal(0, sigma) (BRIEF §3)
    time_warp: 0.8  # exponent w of the human timing warp tau^w (peak near 0.39 T, Paulignan 1991); 1 = pure minimum jerk
    gain: 2  # gripper velocity = gain * measured hand velocity
    via_margin_mean: 0.03  # m, clearance margin m ~ N(mean, sd) beyond r_obs + r_gripper (BRIEF §3)
    via_margin_sd: 0.01  # m
    via_offset_factor: 1.1  # via point distance from the obstacle centre, in clearances (the chord through it cuts inside)
    via_side_beta: 10  # 1/m, softmax over path length choosing the detour side (BRIEF §3)
    replan_period_s: 0.15  # s, re-planning interval from the observed state (BRIEF §3)
    delay_s: 0.12  # s, visuomotor delay of the observed state
    noise_signal: 0.1  # signal-dependent motor noise on each re-planned command u (remaining displacement): u += k |u| eps (Harris & Wolpert 1998)
    noise_const_m: 0.001  # m, constant motor noise added to each re-planned command
    correction_threshold: 1  # corrective submovement when the endpoint misses by more than this * object radius (half the width, Meyer 1988)
    correction_duration_s: [0.15, 0.25]  # s, corrective submovement duration
    max_corrections: 3  # corrective submovements per leg at most
    hesitation_prob: 0.2  # probability of one hesitation per episode (BRIEF §3)
    hesitation_speed: [0.1, 0.3]  # speed factor while hesitating
    hesitation_duration_s: [0.2, 0.6]  # s
    hesitation_window: 0.6  # hesitations start in the first fraction of the reach
    switch_hazard: 0.15  # 1/s, goal-switch hazard during the switch window (at most one switch)
    switch_window: 0.6  # switches happen in the first fraction of the reach
    grab_duration_s: [0.2, 0.4]  # s, grab strength ramp 0 -> 1
    release_duration_s: [0.15, 0.3]  # s, grab strength ramp 1 -> 0 at the goal
    end_hold_s: [0.1, 0.3]  # s, the hand rests after the release, then the episode ends
    grab_noise: 0.02  # sd of the reported grab strength
    hand_start_x: [-0.08, 0.08]  # m, hand start x in the sensor frame (BRIEF §3: +-80 mm)
    hand_start_z: [-0.08, 0.08]  # m, hand start z in the sensor frame (+-80 mm)
    hand_start_height: [0.15, 0.3]  # m, hand start height above the sensor (150-300 mm)
    height_wander_m: 0.01  # m, amplitude of slow vertical hand drift
    yaw_sd_deg: 5  # deg, per-episode offset of the palm yaw
    yaw_follow: 0.3  # fraction of the heading change the palm yaw follows
    pause_near_obstacle_m: 0  # m, pause once per obstacle when the gripper comes this close to its mean clearance circle (r_obs + r_gripper + via_margin_mean; 0 = never; style cautious)
    pause_speed: [0, 0.15]  # speed factor while pausing
    pause_duration_s: [0.3, 0.8]  # s
    curve_offset_m: [0, 0]  # m, sideways bow of each movement's first leg through an extra via point (0 = straight; style curved)
    tremor_amp_m: 0  # m, amplitude of a sinusoidal hand tremor per axis (0 = none; style tremor)
    tremor_hz: [5, 8]  # Hz, tremor frequency, drawn per episode
    start_delay_s: [0, 0]  # s, reaction time before the reach starts (style delayed)
    height_drift_mps: 0  # m/s, bound of a linear hand height drift drawn per episode (style drift)
    progress_tracking: false  # re-plans re-time the rest of a leg from the observed progress when the gripper is ahead of the plan (time-to-go from the remaining distance, Hoff & Arbib 1993); false keeps the leg's end time (the training data)
  sensor:
    bias_sd_m: 0.005  # m, per-session position bias N(0, sd) (Weichert 2013)
    noise_base_m: 0.0005  # m, position noise sd near the sensor (Guna 2014)
    noise_height_ref_m: 0.25  # m, noise grows above this height
    noise_height_scale_m: 0.1  # m, sd = base * (1 + max(0, h - ref) / scale)
    velocity_noise_mps: 0.01  # m/s, sd of reported palm velocity (assumption: smoothed sensor velocity)
    angle_noise_deg: 2  # deg, rotation noise of normals and yaw
    p_loss: 0.003  # per-frame probability of losing tracking (Markov)
    mean_gap_frames: 4  # mean length of a tracking gap in frames
    period_jitter_s: 0.002  # s, sample period jitter (uniform +-)
  splits:
    test_per_group: 10  # test episodes per trajectory group (thesis §4: 5 x 10)
    val_fraction: 0.15  # fraction of the non-test episodes held out for early stopping
