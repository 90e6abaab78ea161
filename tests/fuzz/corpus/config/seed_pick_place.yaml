# Default simulated pick-and-place dataset (scenario A), thesis-sized:
# 467 episodes at 60 Hz (thesis §4: 467 episodes, 113 790 samples).
# Every key not listed here takes its documented default; see the full
# resolved config with:  teleintent simulate --config configs/sim/pick_place.yaml --print-config
name: pick_place
seed: 1
threads: 2
out: data/pick_place.h5
sim:
  scenario: pick_place
  episodes: 467
  rate_hz: 60
  scene:
    num_objects: 3
    obstacles_min: 1
    obstacles_max: 2
  splits:
    test_per_group: 10   # stratified 5 x 10 test set (thesis §4.1)
    val_fraction: 0.15
