# Shared autonomy in closed loop (docs/assist.md): 200 seeded scenes of the
# default operator, each run with no assistance and with every predictor x
# arbitration; the learned predictors come from the shipped blended run.
#   teleintent assist --config configs/assist/pick_place.yaml
name: assist
seed: 1
threads: 1
assist:
  blended_run: latest        # newest experiments/runs/blended_mlp-*
  episodes: 200
  scene_seed: 11             # not a seed of the training data (pick_place.yaml: 1, zoo: 2)
  predictors: [none, baseline, lstm, blended, oracle]
  arbitrations: [ramp, entropy, concentration, handover]
  figure_arbitration: handover  # the figures' rows: the arbitration under which the learned predictors save time
  arbitration:
    alpha_max: 0.7
    p_lo: 0.4
    p_hi: 0.9
    h_lo: 0.2
    h_hi: 0.8
    c_lo: 5
    c_hi: 60
    yield_to_operator: true
sim:
  rate_hz: 60
  scene:
    num_objects: 3
    obstacles_min: 1
    obstacles_max: 2
  operator:
    progress_tracking: true  # carried ahead, the operator goes on from there (docs/assist.md)
