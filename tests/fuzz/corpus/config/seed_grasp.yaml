# Default simulated grasp dataset (scenario B): 60 scene settings x 4 objects
# x 2 grasp types = 480 episodes (thesis §4: 467 effective, 75 485 samples)
# with 100x100 depth frames. Full resolved config:
#   teleintent simulate --config configs/sim/grasp.yaml --print-config
name: grasp
seed: 1
threads: 2
out: data/grasp.h5
sim:
  scenario: grasp
  scenes: 60
  rate_hz: 60
  scene:
    num_objects: 4
  splits:
    test_scenes: 5    # 5 x 8 = 40 test episodes, 5 per (object, grasp type)
    val_scenes: 8
