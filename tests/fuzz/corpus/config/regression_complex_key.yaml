# Defaus=  480 episodes (thesis Â§4: 467 effective, 75 485 samples)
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
? splits:
    test_scenes: 5    # 5 x 8 = 40 test episodes, 5 perÿ( joÿbÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿect, grasp type)
    val_scenes: 8
