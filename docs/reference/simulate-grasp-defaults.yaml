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
  scenario: grasp  # simulated scenario: A pick_place, B grasp (depth camera)
  scenes: 60  # scene settings, each giving objects x 2 episodes (thesis §4: 60 -> 480, 467 effective)
  episodes_per_scene: 0  # episodes per scene setting, cycling through (object, top | side); 0 = all 2 x num_objects (the thesis)
  rate_hz: 60  # Hz, sensor and camera rate
  scene:
    num_objects: 4  # graspable cylinders (thesis §4.2: 4)
    object_x: [-0.2, 0.2]  # m, object x
    object_y: [0.45, 0.7]  # m, object y
    object_radius: [0.025, 0.04]  # m
    object_height: [0.08, 0.16]  # m
    min_gap: 0.07  # m, free space between neighbouring cylinders (room for the hand)
  operator:
    duration_base_s: 0.4  # s, reach duration = (base + per_m * path length) * speed factor
    duration_per_m: 2.5  # s/m
    leg_duration_s: [0.8, 2]  # s, clamp of the reach leg's duration (BRIEF §3, B: 0.8-2 s)
    speed_factor_sigma: 0.25  # per-operator duration factor ~ LogNormal(0, sigma)
    time_warp: 0.8  # human timing warp tau^w (Paulignan 1991)
    replan_period_s: 0.15  # s, re-planning interval
    noise_signal: 0.1  # signal-dependent motor noise k |u| (Harris & Wolpert 1998)
    noise_const_m: 0.001  # m, constant motor noise per re-plan
    approach_m: 0.05  # m, the final straight approach (top: vertical, side: horizontal)
    approach_duration_s: [0.3, 0.6]  # s, duration of the final approach (times the speed factor): the slow, guided end of a grasp
    top_contact_sd_m: 0.005  # m, top contact scatter on the cap (BRIEF: +-5 mm)
    side_height: [0.3, 0.7]  # side contact height as a fraction of the object height
    side_angle_deg: 10  # deg, side contact direction scatter about the approach
    palm_offset_m: 0.02  # m, palm centre distance from the contact point along the normal
    converge: 0.75  # fraction of the reach by which the palm orientation has converged
    hold_s: [0.2, 0.5]  # s, the hand holds after contact, then the episode ends
    grab_noise: 0.02  # sd of the reported grab strength
    hand_start_x: [-0.08, 0.08]  # m, hand start x in the sensor frame (+-80 mm)
    hand_start_z: [-0.08, 0.08]  # m, hand start z in the sensor frame (+-80 mm)
    hand_start_height: [0.15, 0.3]  # m, hand start height above the sensor
    sensor_origin: [0, 0.15, 0.05]  # world position of the sensor origin (world = origin + (x, -z, y)_sensor)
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
  camera:
    width: 640  # native image width (px)
    height: 480  # native image height (px)
    hfov: 1.047  # horizontal field of view (rad; BRIEF §3: 1.047)
    crop: 360  # centre crop (px; thesis §3.3.1: 360)
    out: 100  # stored image size (thesis: 100)
    supersample: 3  # sub-samples per stored pixel and axis (valid minimum)
    position: [0, 0.05, 0.95]  # camera position in the world (m); keeps all objects inside the crop
    look_at: [0, 0.57, 0.05]  # point on the optical axis (m)
    clip_near: 0.3  # m, nearer returns are invalid (0)
    clip_far: 3  # m, farther returns are invalid (0)
    noise_base_mm: 1.2  # axial noise sigma_z = base + quad (z - 0.4)^2 (Nguyen 2012)
    noise_quad_mm: 1.9  # see noise_base_mm
    noise_grazing_mm: 0.1  # grazing term: + this * z^1.5 * theta^2 / (pi/2 - theta)^2
    max_incidence_deg: 80  # returns at grazing angles above this are invalid
    lateral_jitter_px: 0.5  # lateral jitter in native pixels
    hand_radius: 0.04  # m, the hand is a sphere of this radius at the palm
    orbit_azimuth_deg: 0  # per scene, the camera turns about the vertical through look_at by U(-this, this) deg (0: fixed pose)
    orbit_elevation_deg: 0  # per scene, the elevation of the optical axis changes by U(-this, this) deg (kept in [10, 85])
    orbit_distance: 0  # per scene, the camera's distance to look_at scales by 1 + U(-this, this)
    look_at_jitter: 0  # per scene, look_at moves by U(-this, this) m in world x and y
  splits:
    test_scenes: 5  # scenes whose 8 episodes form the test set (5 -> 5 per object and grasp type, thesis: 40)
    val_scenes: 8  # scenes held out for early stopping
