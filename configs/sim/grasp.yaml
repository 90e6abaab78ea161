# Default simulated grasp dataset (scenario B): 120 scene settings x 4 objects
# x 2 grasp types = 960 episodes with 100x100 depth frames, twice the
# thesis's 480 (§4: 467 effective, 75 485 samples; `--set sim.scenes=60`).
# Full resolved config:
#   teleintent simulate --config configs/sim/grasp.yaml --print-config
# Three choices beyond BRIEF §3, so that the grasp network does not learn one
# view of one table (docs/transfer.md, docs/simulator.md "Depth camera"):
# objects over a wider area and range of sizes, a camera pose drawn per
# scene around the fixed one, and twice the scenes (docs/transfer.md, "Twice
# the grasp scenes"). BRIEF's one fixed pose:
#   --set sim.camera.orbit_azimuth_deg=0 --set sim.camera.orbit_elevation_deg=0
#   --set sim.camera.orbit_distance=0 --set sim.camera.look_at_jitter=0
name: grasp
seed: 1
threads: 2
out: data/grasp.h5
sim:
  scenario: grasp
  scenes: 120                   # the thesis: 60
  rate_hz: 60
  scene:
    num_objects: 4
    object_x: [-0.22, 0.22]     # BRIEF-sized scenes: [-0.2, 0.2]
    object_y: [0.32, 0.72]      # [0.45, 0.70]
    object_radius: [0.02, 0.05] # [0.025, 0.04]
    object_height: [0.07, 0.22] # [0.08, 0.16]
  camera:
    orbit_azimuth_deg: 90       # per scene: about the vertical through look_at, U(-90, 90) deg
    orbit_elevation_deg: 20     # 60 deg down, U(-20, 20)
    orbit_distance: 0.15        # 1.04 m, x U(0.85, 1.15)
    look_at_jitter: 0.03        # m, in x and y
  splits:
    test_scenes: 5    # 5 x 8 = 40 test episodes, 5 per (object, grasp type), as the thesis's
    val_scenes: 8
