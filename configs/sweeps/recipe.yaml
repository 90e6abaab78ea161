# Ablation of the shipped Beta-LSTM recipe (issue 15), one factor at a time
# from configs/models/beta_lstm.yaml: the loss, the 30 % blender hold-out
# (blend_fraction 0 = the LSTM trains on every training episode, as with
# out-of-fold blending), the learning-rate schedule, feature standardisation
# and the look-back. Each point reports the per-step correct rate on the
# validation split (the same episodes for every point).
#   teleintent sweep --config configs/sweeps/recipe.yaml --jobs 2
name: recipe
command: train
base: configs/models/beta_lstm.yaml
points:
  # the shipped recipe itself and the thesis's 7 features are points of
  # configs/sweeps/feature_selection.yaml ("line frame (scene-aware)",
  # "7 relative unknown"); the reproduction's report sets both tables together
  - label: "loss param (thesis)"
    set: {model.loss: param}
  - label: "loss nll"
    set: {model.loss: nll}
  - label: "no blender hold-out"
    set: {data.blend_fraction: 0.0}
  - label: "schedule none"
    set: {train.schedule: none}
  - label: "schedule cosine"
    set: {train.schedule: cosine}
  - label: "no normalisation"
    set: {data.normalize: false}
  - label: "look-back 3"
    set: {data.lookback: 3}
  - label: "look-back 15"
    set: {data.lookback: 15}
metrics: [val_correct_reach, val_correct_all]
