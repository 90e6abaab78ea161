# Shared autonomy per operator style: configs/assist/pick_place.yaml with
# every scene's operator drawn from the seven styles of the operator zoo
# (configs/sim/pick_place_zoo.yaml), so the run also writes
# table_assist_styles (time saved against none per style, paired on that
# style's scenes). 700 scenes: about 100 per style.
#   teleintent assist --config configs/assist/zoo.yaml
name: assist_zoo
seed: 1
threads: 1
assist:
  blended_run: latest        # newest experiments/runs/blended_mlp-*
  episodes: 700
  scene_seed: 11
  predictors: [none, baseline, lstm, blended, oracle]
  arbitrations: [ramp, entropy, concentration, handover]
  figure_arbitration: handover  # the figures' rows: the arbitration under which the learned predictors save time
sim:
  rate_hz: 60
  scene:
    num_objects: 3
    obstacles_min: 1
    obstacles_max: 2
  operator:
    progress_tracking: true  # carried ahead, the operator goes on from there (docs/assist.md)
    style: mixed
    styles: [default, cautious, fast, curved, tremor, delayed, drift]
